//! Writing a calibration back into its motion file: the file's own text
//! with only each axis's `out_min`, `out_max` and `home` changed
//! (toml_edit keeps comments, order and layout), the old file kept beside
//! it as `FILE.bak`.

use super::state::JogAxis;
use anyhow::{Context, Result, anyhow};
use std::path::{Path, PathBuf};
use toml_edit::{DocumentMut, Item, Table, Value};

/// Writes `axes`' calibration into `path`; returns the backup's path.
///
/// # Errors
/// A file that cannot be read, parsed or written, or an axis it does not
/// have.
pub fn save(path: &Path, axes: &[JogAxis]) -> Result<PathBuf> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let new = edit(&text, axes)?;
    let mut backup = path.as_os_str().to_owned();
    backup.push(".bak");
    let backup = PathBuf::from(backup);
    std::fs::copy(path, &backup).with_context(|| format!("writing {}", backup.display()))?;
    // Written beside it and renamed over it: never half a file.
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".new");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, new).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("replacing {}", path.display()))?;
    Ok(backup)
}

/// `text` with the calibration of `axes` in it.
///
/// # Errors
/// Text that is not TOML, or an axis it does not have.
pub fn edit(text: &str, axes: &[JogAxis]) -> Result<String> {
    let mut doc: DocumentMut = text.parse().context("the motion file is not TOML")?;
    let tables = doc
        .get_mut("axis")
        .and_then(Item::as_array_of_tables_mut)
        .ok_or_else(|| anyhow!("the motion file has no [[axis]] tables"))?;
    for a in axes {
        let t = tables
            .iter_mut()
            .find(|t| t.get("name").and_then(Item::as_str) == Some(a.name.as_str()))
            .ok_or_else(|| anyhow!("the motion file has no axis named {}", a.name))?;
        set(t, "out_min", i64::from(a.out_min).into());
        set(t, "out_max", i64::from(a.out_max).into());
        // Home to a millionth of a unit, as a person would write it.
        let home = (a.home * 1e6).round() / 1e6;
        set(t, "home", home.into());
    }
    Ok(doc.to_string())
}

/// Sets `key` in `t` to `v`, keeping the old value's spacing and comment.
fn set(t: &mut Table, key: &str, mut v: Value) {
    match t.get_mut(key).and_then(Item::as_value_mut) {
        Some(old) => {
            *v.decor_mut() = old.decor().clone();
            *old = v;
        }
        None => {
            t.insert(key, Item::Value(v));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(name: &str, out_min: i32, out_max: i32, home: f64) -> JogAxis {
        JogAxis {
            out_min,
            out_max,
            home,
            ..super::super::state::test_axis(name)
        }
    }

    #[test]
    fn only_the_calibration_changes_comments_and_layout_stay() {
        let text = "\
# The head.
rate_hz = 50
[controller]
protocol = \"maestro\"   # USB

[[axis]]
name = \"pan\"
channel = 0
min = -90.0
max = 90.0
out_min = 1000   # guessed
out_max = 2000

[[axis]]
# tilt has no calibration yet
name = \"tilt\"
channel = 1
min = -45.0
max = 45.0

[[move]]
to = { pan = 10.0 }
duration = 1.0
";
        let got = edit(
            text,
            &[axis("pan", 1100, 1900, -12.5), axis("tilt", 2100, 900, 0.0)],
        )
        .unwrap();
        let want = "\
# The head.
rate_hz = 50
[controller]
protocol = \"maestro\"   # USB

[[axis]]
name = \"pan\"
channel = 0
min = -90.0
max = 90.0
out_min = 1100   # guessed
out_max = 1900
home = -12.5

[[axis]]
# tilt has no calibration yet
name = \"tilt\"
channel = 1
min = -45.0
max = 45.0
out_min = 2100
out_max = 900
home = 0.0

[[move]]
to = { pan = 10.0 }
duration = 1.0
";
        assert_eq!(got, want);
        assert!(edit(text, &[axis("roll", 1, 2, 0.0)]).is_err());
    }
}
