//! Number formatting for large text outputs, byte for byte what `format!("{v}")` gives.
//!
//! Rust's `Display` for `f64` writes the shortest digits that read back to the same value,
//! never with an exponent. [`push_f64`] takes the same shortest digits from `zmij` (a
//! Schubfach formatter, several times faster than the standard one) and lays them out the
//! `Display` way; integers go through `itoa`. The tests compare both against `format!`.

/// Reusable buffers of the two formatters.
#[derive(Default)]
pub struct Formatter {
    float: zmij::Buffer,
    int: itoa::Buffer,
}

impl Formatter {
    pub fn new() -> Formatter {
        Formatter::default()
    }

    /// Appends `v` as `format!("{v}")` would.
    pub fn push_u64(&mut self, out: &mut Vec<u8>, v: u64) {
        out.extend_from_slice(self.int.format(v).as_bytes());
    }

    /// Appends `v` as `format!("{v}")` would: shortest round-trip digits, plain decimal
    /// notation, `inf`, `-inf`, `NaN`, `-0` for negative zero.
    pub fn push_f64(&mut self, out: &mut Vec<u8>, v: f64) {
        if v.is_nan() {
            out.extend_from_slice(b"NaN");
            return;
        }
        if v.is_sign_negative() {
            out.push(b'-');
        }
        if v.is_infinite() {
            out.extend_from_slice(b"inf");
            return;
        }
        if may_tie(v) {
            use std::io::Write;
            // cannot fail: writing to a vector
            let _ = write!(out, "{}", v.abs());
            return;
        }
        let s = self.float.format_finite(v.abs()).as_bytes();
        // split "DIGITS[.DIGITS][e[+-]EXP]" into its digits, the point's place and the exponent
        let mut digits = [0u8; 32];
        let mut n = 0usize;
        let mut point = None;
        let mut exp = 0i32;
        let mut k = 0;
        while k < s.len() {
            match s[k] {
                b'0'..=b'9' if n < digits.len() => {
                    digits[n] = s[k];
                    n += 1;
                }
                b'.' => point = Some(n),
                b'e' | b'E' => {
                    let (neg, rest) = match s.get(k + 1) {
                        Some(b'-') => (true, &s[k + 2..]),
                        Some(b'+') => (false, &s[k + 2..]),
                        _ => (false, &s[k + 1..]),
                    };
                    for &c in rest.iter().filter(|c| c.is_ascii_digit()) {
                        exp = exp * 10 + (c - b'0') as i32;
                    }
                    if neg {
                        exp = -exp;
                    }
                    break;
                }
                _ => {}
            }
            k += 1;
        }
        // value = 0.DIGITS × 10^e
        let mut e = point.unwrap_or(n) as i32 + exp;
        let mut d = &digits[..n];
        while let [b'0', rest @ ..] = d {
            d = rest;
            e -= 1;
        }
        while let [rest @ .., b'0'] = d {
            d = rest;
        }
        if d.is_empty() {
            out.push(b'0');
            return;
        }
        let len = d.len() as i32;
        if e <= 0 {
            out.extend_from_slice(b"0.");
            out.extend(std::iter::repeat_n(b'0', (-e) as usize));
            out.extend_from_slice(d);
        } else if e >= len {
            out.extend_from_slice(d);
            out.extend(std::iter::repeat_n(b'0', (e - len) as usize));
        } else {
            out.extend_from_slice(&d[..e as usize]);
            out.push(b'.');
            out.extend_from_slice(&d[e as usize..]);
        }
    }
}

/// Whether the exact value of `v` has 18 significant decimal digits or fewer (or `v` is
/// subnormal, or 2⁶³ or more). Only then can two shortest decimals be equally close to it,
/// and the two formatters break such ties differently (`zmij` to even, `Display` up); a
/// tie needs 17 or 18 exact digits, so the common values, which have dozens, never take
/// the slow path.
fn may_tie(v: f64) -> bool {
    let bits = v.to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32;
    if exp == 0 {
        return true;
    }
    let m = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let tz = m.trailing_zeros();
    // v = odd · 2^e
    let odd = (m >> tz) as u128;
    let e = exp - 1075 + tz as i32;
    let exact = if e >= 0 {
        if e > 10 {
            return true;
        }
        let mut n = odd << e;
        while n.is_multiple_of(10) {
            n /= 10;
        }
        n
    } else {
        // odd · 2^e = odd · 5^-e / 10^-e: the digits are those of odd · 5^-e
        if -e > 27 {
            return false;
        }
        odd * 5u128.pow((-e) as u32)
    };
    exact < 1_000_000_000_000_000_000
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(v: f64) -> String {
        let mut out = Vec::new();
        Formatter::new().push_f64(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn floats_match_display() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5396503935639517,
            3.3279764486808166e-7,
            1e-7,
            1e21,
            1e22,
            123456.0,
            1.5e15,
            1e16,
            2.0f64.powi(60),
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::EPSILON,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1.0 / 3.0,
            100.0,
            0.001,
            // equally close to …323.2 and …323.3
            f64::from_bits(0x4318_0467_b3a7_ed6d),
            262143.0 / 262144.0,
            (1u64 << 53) as f64 - 1.0,
        ];
        for v in special {
            assert_eq!(shown(v), format!("{v}"), "{v:e}");
        }
        // random bit patterns over all exponents, and values of the cells' ranges
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..1_000_000 {
            let v = f64::from_bits(next());
            assert_eq!(shown(v), format!("{v}"), "{:#x}", v.to_bits());
            let w = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let k = next();
            let few_bits = [
                (k >> 11) as f64 * 0.25,
                (k >> 20) as f64 / 1024.0,
                (k >> 40) as f64 / (1u64 << 30) as f64,
            ];
            for v in [w, w * 1e-6, w * 1e3, 1.0 / (w + 1e-300)]
                .into_iter()
                .chain(few_bits)
            {
                assert_eq!(shown(v), format!("{v}"), "{:#x}", v.to_bits());
            }
        }
    }

    #[test]
    fn integers_match_display() {
        let mut f = Formatter::new();
        for v in [0u64, 1, 9, 10, 12345, u32::MAX as u64, u64::MAX] {
            let mut out = Vec::new();
            f.push_u64(&mut out, v);
            assert_eq!(out, v.to_string().into_bytes());
        }
    }
}
