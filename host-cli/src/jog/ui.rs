//! Drawing `servoease jog`'s state: one row per axis, a bar of the
//! controller's range with the calibration marked on it, what was said
//! last and the keys.

use super::state::{Jog, JogAxis};
use crate::error::plain_number;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph, Row, Table};

/// How wide the bar of the controller's range is drawn.
pub const BAR: usize = 31;

/// The controller's range as `BAR` characters: `[` at out_min, `]` at
/// out_max, `h` at home, `|` where the axis is aimed (later marks on top).
pub fn bar(a: &JogAxis) -> String {
    let (lo, hi) = a.limits;
    let mut cells = vec!['-'; BAR];
    let at = |c: i32| {
        let f = f64::from(c - lo) / f64::from((hi - lo).max(1));
        ((f * (BAR - 1) as f64).round().clamp(0.0, (BAR - 1) as f64)) as usize
    };
    let (low, high) = if a.out_min <= a.out_max {
        (a.out_min, a.out_max)
    } else {
        (a.out_max, a.out_min)
    };
    for (c, mark) in [
        (low + a.offset, '['),
        (high + a.offset, ']'),
        (a.controller(a.home), 'h'),
        (a.target, '|'),
    ] {
        if let Some(cell) = cells.get_mut(at(c)) {
            *cell = mark;
        }
    }
    cells.into_iter().collect()
}

/// Draws the whole screen; `title` says what is driven.
pub fn draw(f: &mut Frame<'_>, j: &Jog, title: &str) {
    let [head, body, said, keys] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(3),
        Constraint::Length(1),
        Constraint::Length(1),
    ])
    .areas(f.area());
    let torque = if j.torque { "torque on" } else { "torque off" };
    let saved = if j.dirty { "  (not saved)" } else { "" };
    f.render_widget(
        Paragraph::new(format!("servoease jog  {title}  {torque}{saved}")),
        head,
    );
    let header = Row::new([
        "", "axis", "ch", "target", "sent", "user", "read", "out_min", "out_max", "home", "range",
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    let opt = |v: Option<i32>| v.map_or_else(|| "-".to_string(), |v| v.to_string());
    let rows = j.axes.iter().enumerate().map(|(k, a)| {
        let mark = if k == j.selected { ">" } else { " " };
        let row = Row::new([
            mark.to_string(),
            a.name.clone(),
            a.channel.to_string(),
            a.target.to_string(),
            opt(a.sent),
            a.sent.map_or_else(|| "-".into(), |c| num_short(a.user(c))),
            opt(a.read),
            a.out_min.to_string(),
            a.out_max.to_string(),
            num_short(a.home),
            bar(a),
        ]);
        if k == j.selected {
            row.style(Style::default().add_modifier(Modifier::REVERSED))
        } else {
            row
        }
    });
    let widths = [
        Constraint::Length(1),
        Constraint::Length(12),
        Constraint::Length(3),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(8),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(BAR as u16),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::default().borders(Borders::TOP | Borders::BOTTOM)),
        body,
    );
    let line = match &j.typing {
        // In controller units, as the target column shows them.
        Some(t) => format!(
            "target for {} in controller units ({}): {t}_",
            j.axes.get(j.selected).map_or("", |a| &a.name),
            j.axes
                .get(j.selected)
                .map_or_else(String::new, |a| format!("{}..{}", a.limits.0, a.limits.1))
        ),
        None => j.message.clone(),
    };
    f.render_widget(Paragraph::new(Line::from(line)), said);
    f.render_widget(
        Paragraph::new("↑↓ axis  ←→ nudge (Shift ×10)  = target (controller units)  [ ] h min/max/home  r reverse  t torque  s save  q quit"),
        keys,
    );
}

/// A user value in at most 7 characters.
fn num_short(v: f64) -> String {
    let s = plain_number((v * 100.0).round() / 100.0);
    if s.len() > 7 { format!("{v:.1}") } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_marks_the_calibration_on_the_controllers_range() {
        // 500..2500 in 31 cells: 66.7 µs a cell. out_min 1000 at cell 7.5
        // → 8, out_max 2000 at 22.5 → 23 (rounded half up), home 0° = 1500
        // at 15, aimed at 2500: the last cell.
        let a = JogAxis {
            target: 2500,
            ..super::super::state::test_axis("pan")
        };
        let b = bar(&a);
        assert_eq!(b.chars().count(), BAR);
        let at = |c: char| b.chars().position(|x| x == c);
        assert_eq!(at('['), Some(8));
        assert_eq!(at(']'), Some(23));
        assert_eq!(at('h'), Some(15));
        assert_eq!(at('|'), Some(30));
    }
}
