//! The keyboard: space run/pause, S step, H panels, R reset view, 1–7 colour by, ? the list
//! of keys. Keys act as soon as the window has focus, whatever widget has the pointer, except
//! while a text or number field takes the typing.

use super::ExplorerApp;
use super::sim::SimCommand;
use crate::render::view::ColorBy;
use egui::{Align2, Key, Modifiers};

/// The keys and what they do, as the `?` overlay and the user guide list them.
pub const KEYS: [(&str, &str); 7] = [
    ("space", "run / pause"),
    ("S", "one step (pauses first)"),
    ("H", "hide / show the panels"),
    ("R", "reset the view (the default camera)"),
    (
        "1 – 7",
        "colour by LFFS, spin, ΔE_k, E_el, v_y, φ_local, species",
    ),
    ("?", "show / hide this list"),
    ("Esc", "close this list"),
];

/// What the window does on a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Action {
    RunPause,
    Step,
    Panels,
    ResetView,
    ColourBy(usize),
    KeyList,
    CloseKeyList,
}

/// The digit keys, in the order of [`ColorBy::ALL`].
const DIGITS: [Key; 7] = [
    Key::Num1,
    Key::Num2,
    Key::Num3,
    Key::Num4,
    Key::Num5,
    Key::Num6,
    Key::Num7,
];

/// Takes this frame's presses of the window's keys out of the input (so that a focused button
/// does not also take the space bar).
fn actions(input: &mut egui::InputState) -> Vec<Action> {
    let mut out = vec![];
    let mut take = |key: Key, a: Action| {
        for _ in 0..input.count_and_consume_key(Modifiers::NONE, key) {
            out.push(a);
        }
    };
    take(Key::Space, Action::RunPause);
    take(Key::S, Action::Step);
    take(Key::H, Action::Panels);
    take(Key::R, Action::ResetView);
    for (k, key) in DIGITS.into_iter().enumerate() {
        take(key, Action::ColourBy(k));
    }
    take(Key::Questionmark, Action::KeyList);
    take(Key::Escape, Action::CloseKeyList);
    // Where the keyboard reports `?` as shift + slash.
    if input.consume_key(Modifiers::SHIFT, Key::Slash) {
        out.push(Action::KeyList);
    }
    out
}

impl ExplorerApp {
    /// Acts on this frame's keys, unless a text field has the keyboard.
    pub(super) fn keys(&mut self, ui: &egui::Ui) {
        if ui.ctx().egui_wants_keyboard_input() {
            return;
        }
        for a in ui.input_mut(actions) {
            self.act(a);
        }
    }

    fn act(&mut self, a: Action) {
        match a {
            Action::RunPause => self.send(if self.running() {
                SimCommand::Pause
            } else {
                SimCommand::Run
            }),
            Action::Step => self.send(SimCommand::Step),
            Action::Panels => self.panels = !self.panels,
            Action::ResetView => self.reset_view(),
            Action::ColourBy(k) => {
                if let Some(&c) = ColorBy::ALL.get(k)
                    && c != self.opts.color_by
                {
                    self.opts.color_by = c;
                    self.auto_range = true;
                }
            }
            Action::KeyList => self.key_list = !self.key_list,
            Action::CloseKeyList => self.key_list = false,
        }
    }

    /// The list of keys over the view (`?`).
    pub(super) fn key_list_overlay(&mut self, ctx: &egui::Context) {
        if !self.key_list {
            return;
        }
        let mut open = true;
        egui::Window::new("Keys")
            .anchor(Align2::CENTER_CENTER, [0.0, 0.0])
            .collapsible(false)
            .resizable(false)
            .open(&mut open)
            .show(ctx, |ui| {
                egui::Grid::new("keys").striped(true).show(ui, |ui| {
                    for (key, what) in KEYS {
                        ui.strong(key);
                        ui.label(what);
                        ui.end_row();
                    }
                });
                ui.weak("Mouse: drag to orbit, right-drag to pan, wheel to zoom, click to pick.");
            });
        if !open {
            self.key_list = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(key: Key, modifiers: Modifiers) -> egui::Event {
        egui::Event::Key {
            key,
            physical_key: None,
            pressed: true,
            repeat: false,
            modifiers,
        }
    }

    fn actions_of(events: Vec<egui::Event>) -> Vec<Action> {
        let ctx = egui::Context::default();
        let mut got = vec![];
        let _ = ctx.run_ui(
            egui::RawInput {
                events,
                ..Default::default()
            },
            |ui| got = ui.input_mut(actions),
        );
        got
    }

    #[test]
    fn each_key_maps_to_its_action_and_is_taken_once() {
        let got = actions_of(vec![
            press(Key::Space, Modifiers::NONE),
            press(Key::S, Modifiers::NONE),
            press(Key::H, Modifiers::NONE),
            press(Key::R, Modifiers::NONE),
            press(Key::Num7, Modifiers::NONE),
            press(Key::Questionmark, Modifiers::SHIFT),
            press(Key::Slash, Modifiers::SHIFT),
            press(Key::Escape, Modifiers::NONE),
        ]);
        assert_eq!(
            got,
            vec![
                Action::RunPause,
                Action::Step,
                Action::Panels,
                Action::ResetView,
                Action::ColourBy(6),
                Action::KeyList,
                Action::CloseKeyList,
                Action::KeyList,
            ]
        );
    }

    #[test]
    fn shortcuts_with_ctrl_and_a_plain_slash_are_left_alone() {
        let got = actions_of(vec![
            press(Key::S, Modifiers::CTRL),
            press(Key::R, Modifiers::COMMAND),
            press(Key::Slash, Modifiers::NONE),
            press(Key::Num8, Modifiers::NONE),
        ]);
        assert_eq!(got, vec![]);
    }
}
