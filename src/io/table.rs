//! Flat records as CSV through serde: the header is the record's field names, a row its
//! numbers (written as [`Csv`] writes them), and reading goes by header name, so one struct
//! is the whole schema of its file.

use super::Csv;
use serde::de::value::Error as ValueError;
use serde::de::{self, DeserializeOwned, IntoDeserializer, Visitor};
use serde::ser::{self, Impossible};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A table that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    // the reason is part of the message and not a `source`, so a chain prints it once
    #[error("{file}: cannot read: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{file}:{line}: {reason}")]
    Row {
        file: String,
        line: usize,
        reason: String,
    },
}

/// The column names of record `T`: its serde field names, in declaration order.
pub fn header<T: Deserialize<'static>>() -> &'static [&'static str] {
    let mut names = None;
    let _ = T::deserialize(FieldNames(&mut names));
    names.unwrap_or(&[])
}

/// The cells of one record, in header order.
pub fn values<T: Serialize>(row: &T) -> Result<Vec<f64>, ValueError> {
    let mut values = Vec::new();
    row.serialize(RowSerializer(&mut values))?;
    Ok(values)
}

/// A CSV table of `rows` under the header of `T`.
pub fn to_csv<T: Serialize + Deserialize<'static>>(rows: &[T]) -> Result<Csv, ValueError> {
    let mut csv = Csv::new(header::<T>());
    let mut values = Vec::new();
    for r in rows {
        values.clear();
        r.serialize(RowSerializer(&mut values))?;
        csv.row(&values);
    }
    Ok(csv)
}

/// Reads the CSV file at `path` into records `T`, by column name: unknown columns are skipped
/// and missing ones take what `T` gives them by default (`#[serde(default)]`).
pub fn read_csv<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, TableError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|err| TableError::Io {
        file: file.clone(),
        err,
    })?;
    parse_csv(&text, &file)
}

/// [`read_csv`] of `text`, with `file` naming it in errors.
pub fn parse_csv<T: DeserializeOwned>(text: &str, file: &str) -> Result<Vec<T>, TableError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let mut rows = Vec::new();
    for (ln, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let row_err = |reason: String| TableError::Row {
            file: file.to_string(),
            line: ln + 2,
            reason,
        };
        if cells.len() < header.len() {
            return Err(row_err("too few columns".into()));
        }
        let row = T::deserialize(RowDeserializer {
            header: &header,
            cells: &cells,
        })
        .map_err(|e| row_err(e.to_string()))?;
        rows.push(row);
    }
    Ok(rows)
}

/// Records the field names a struct's `Deserialize` announces, then stops.
struct FieldNames<'a>(&'a mut Option<&'static [&'static str]>);

impl<'de> de::Deserializer<'de> for FieldNames<'_> {
    type Error = ValueError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, ValueError> {
        Err(de::Error::custom("a table record must be a struct"))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, ValueError> {
        *self.0 = Some(fields);
        Err(de::Error::custom("field names only"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

/// One row as a map from column name to cell.
struct RowDeserializer<'a> {
    header: &'a [&'a str],
    cells: &'a [&'a str],
}

impl<'de> de::Deserializer<'de> for RowDeserializer<'_> {
    type Error = ValueError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_map(RowAccess {
            header: self.header,
            cells: self.cells,
            next: 0,
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier
        ignored_any
    }
}

struct RowAccess<'a> {
    header: &'a [&'a str],
    cells: &'a [&'a str],
    next: usize,
}

impl<'de> de::MapAccess<'de> for RowAccess<'_> {
    type Error = ValueError;

    fn next_key_seed<K: de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ValueError> {
        match self.header.get(self.next) {
            Some(name) => seed.deserialize((*name).into_deserializer()).map(Some),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, ValueError> {
        let k = self.next;
        self.next += 1;
        seed.deserialize(Cell(self.cells[k].trim()))
            .map_err(|e| de::Error::custom(format_args!("column {}: {e}", self.header[k])))
    }
}

/// One cell: a number, read as `f64` first (the writer writes every column as one).
struct Cell<'a>(&'a str);

impl Cell<'_> {
    fn number(&self) -> Result<f64, ValueError> {
        self.0
            .parse::<f64>()
            .map_err(|e| de::Error::custom(format_args!("{e}: {:?}", self.0)))
    }

    /// A whole number in `0..=max`.
    fn whole(&self, max: f64) -> Result<f64, ValueError> {
        let v = self.number()?;
        if v >= 0.0 && v.fract() == 0.0 && v <= max {
            Ok(v)
        } else {
            Err(de::Error::custom(format_args!(
                "expected a whole number in 0..={max}, got {:?}",
                self.0
            )))
        }
    }
}

impl<'de> de::Deserializer<'de> for Cell<'_> {
    type Error = ValueError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_f64(self.number()?)
    }

    fn deserialize_u8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_u8(self.whole(f64::from(u8::MAX))? as u8)
    }

    fn deserialize_u32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_u32(self.whole(f64::from(u32::MAX))? as u32)
    }

    fn deserialize_u64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_u64(self.whole(u64::MAX as f64)? as u64)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ValueError> {
        visitor.visit_unit()
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u16 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier
    }
}

/// Collects a flat struct's numbers as `f64`, the way [`Csv::row`] takes them.
struct RowSerializer<'a>(&'a mut Vec<f64>);

fn unsupported<T>(what: &str) -> Result<T, ValueError> {
    Err(ser::Error::custom(format_args!(
        "a table record holds numbers only, not {what}"
    )))
}

impl ser::Serializer for RowSerializer<'_> {
    type Ok = ();
    type Error = ValueError;
    type SerializeSeq = Impossible<(), ValueError>;
    type SerializeTuple = Impossible<(), ValueError>;
    type SerializeTupleStruct = Impossible<(), ValueError>;
    type SerializeTupleVariant = Impossible<(), ValueError>;
    type SerializeMap = Impossible<(), ValueError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), ValueError>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, ValueError> {
        Ok(self)
    }

    fn serialize_bool(self, _: bool) -> Result<(), ValueError> {
        unsupported("bool")
    }
    fn serialize_i8(self, _: i8) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_i16(self, _: i16) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_i32(self, _: i32) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_i64(self, _: i64) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_u8(self, _: u8) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_u16(self, _: u16) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_u32(self, _: u32) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_u64(self, _: u64) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_f32(self, _: f32) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_f64(self, _: f64) -> Result<(), ValueError> {
        unsupported("a bare number")
    }
    fn serialize_char(self, _: char) -> Result<(), ValueError> {
        unsupported("a char")
    }
    fn serialize_str(self, _: &str) -> Result<(), ValueError> {
        unsupported("a string")
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), ValueError> {
        unsupported("bytes")
    }
    fn serialize_none(self) -> Result<(), ValueError> {
        unsupported("an option")
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), ValueError> {
        unsupported("an option")
    }
    fn serialize_unit(self) -> Result<(), ValueError> {
        unsupported("a unit")
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), ValueError> {
        unsupported("a unit struct")
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), ValueError> {
        unsupported("an enum")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), ValueError> {
        unsupported("a newtype")
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), ValueError> {
        unsupported("an enum")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, ValueError> {
        unsupported("a sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ValueError> {
        unsupported("a tuple")
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ValueError> {
        unsupported("a tuple struct")
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ValueError> {
        unsupported("an enum")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ValueError> {
        unsupported("a map")
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ValueError> {
        unsupported("an enum")
    }
}

impl ser::SerializeStruct for RowSerializer<'_> {
    type Ok = ();
    type Error = ValueError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), ValueError> {
        let v = value
            .serialize(NumberSerializer)
            .map_err(|e| ser::Error::custom(format_args!("{key}: {e}")))?;
        self.0.push(v);
        Ok(())
    }

    fn end(self) -> Result<(), ValueError> {
        Ok(())
    }
}

/// One field as `f64` (integers convert as `as f64` does).
struct NumberSerializer;

impl ser::Serializer for NumberSerializer {
    type Ok = f64;
    type Error = ValueError;
    type SerializeSeq = Impossible<f64, ValueError>;
    type SerializeTuple = Impossible<f64, ValueError>;
    type SerializeTupleStruct = Impossible<f64, ValueError>;
    type SerializeTupleVariant = Impossible<f64, ValueError>;
    type SerializeMap = Impossible<f64, ValueError>;
    type SerializeStruct = Impossible<f64, ValueError>;
    type SerializeStructVariant = Impossible<f64, ValueError>;

    fn serialize_i8(self, v: i8) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_i16(self, v: i16) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_i32(self, v: i32) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_i64(self, v: i64) -> Result<f64, ValueError> {
        Ok(v as f64)
    }
    fn serialize_u8(self, v: u8) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_u16(self, v: u16) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_u32(self, v: u32) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_u64(self, v: u64) -> Result<f64, ValueError> {
        Ok(v as f64)
    }
    fn serialize_f32(self, v: f32) -> Result<f64, ValueError> {
        Ok(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<f64, ValueError> {
        Ok(v)
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<f64, ValueError> {
        v.serialize(self)
    }

    fn serialize_bool(self, _: bool) -> Result<f64, ValueError> {
        unsupported("bool")
    }
    fn serialize_char(self, _: char) -> Result<f64, ValueError> {
        unsupported("a char")
    }
    fn serialize_str(self, _: &str) -> Result<f64, ValueError> {
        unsupported("a string")
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<f64, ValueError> {
        unsupported("bytes")
    }
    fn serialize_none(self) -> Result<f64, ValueError> {
        unsupported("an option")
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<f64, ValueError> {
        unsupported("an option")
    }
    fn serialize_unit(self) -> Result<f64, ValueError> {
        unsupported("a unit")
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<f64, ValueError> {
        unsupported("a unit struct")
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<f64, ValueError> {
        unsupported("an enum")
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<f64, ValueError> {
        unsupported("an enum")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, ValueError> {
        unsupported("a sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ValueError> {
        unsupported("a tuple")
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ValueError> {
        unsupported("a tuple struct")
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ValueError> {
        unsupported("an enum")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ValueError> {
        unsupported("a map")
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, ValueError> {
        unsupported("a nested struct")
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ValueError> {
        unsupported("an enum")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
    #[serde(default)]
    struct Rec {
        step: u64,
        #[serde(rename = "x_m")]
        x: f64,
        code: u8,
    }

    #[test]
    fn header_writer_and_reader_share_the_record() {
        assert_eq!(header::<Rec>(), ["step", "x_m", "code"]);
        let rows = [
            Rec {
                step: 3,
                x: 1e-9,
                code: 2,
            },
            Rec {
                step: 40,
                x: -0.5,
                code: 0,
            },
        ];
        let csv = to_csv(&rows).unwrap();
        assert_eq!(csv.text(), "step,x_m,code\n3,0.000000001,2\n40,-0.5,0\n");
        let back: Vec<Rec> = parse_csv(csv.text(), "t.csv").unwrap();
        assert_eq!(back, rows);
    }

    #[test]
    fn reads_by_name_skips_unknown_and_defaults_missing() {
        let back: Vec<Rec> = parse_csv("extra, x_m ,step\n9,2.5,7\n\n", "t.csv").unwrap();
        assert_eq!(
            back,
            [Rec {
                step: 7,
                x: 2.5,
                code: 0
            }]
        );
    }

    #[test]
    fn bad_cells_name_file_line_and_column() {
        let e = parse_csv::<Rec>("step,x_m\n1,2\n2,abc\n", "t.csv").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("t.csv:3: column x_m:"), "{msg}");
        let e = parse_csv::<Rec>("step,x_m\n1.5,2\n", "t.csv").unwrap_err();
        assert!(
            e.to_string()
                .contains("t.csv:2: column step: expected a whole number")
        );
        let e = parse_csv::<Rec>("step,x_m\n1\n", "t.csv").unwrap_err();
        assert_eq!(e.to_string(), "t.csv:2: too few columns");
        let e = read_csv::<Rec>(Path::new("/nonexistent/t.csv")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/t.csv: "));
    }
}
