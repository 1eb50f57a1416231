//! `<stem>_tuned.toml`: the original model file's text with the tuned gains written into its
//! `[esc]` section (comments and everything else kept), and a header saying how it was made.

use vocesc_core::Model;

use crate::sweep::Slot;

/// Replace the value of `key` (or entry `index` of its one-line array) on its line in the
/// `[esc]` section. `None` when the line is not of a shape this edit understands.
fn edit_line(line: &str, key: &str, index: Option<usize>, value: f64) -> Option<String> {
    let trimmed = line.trim_start();
    let rest = trimmed.strip_prefix(key)?;
    let rest = rest.trim_start().strip_prefix('=')?;
    let indent = &line[..line.len() - trimmed.len()];
    // A trailing comment is kept; values are numbers, expressions in quotes or arrays of them,
    // none of which contains '#'.
    let (val, comment) = match rest.find('#') {
        Some(p) => (&rest[..p], &rest[p..]),
        None => (rest, ""),
    };
    let num = format!("{value:?}");
    let new_val = match index {
        None => num,
        Some(i) => {
            let inner = val.trim().strip_prefix('[')?.strip_suffix(']')?;
            let mut items: Vec<String> = inner.split(',').map(|s| s.trim().to_string()).collect();
            *items.get_mut(i)? = num;
            format!("[{}]", items.join(", "))
        }
    };
    let pad = if comment.is_empty() { "" } else { "  " };
    Some(format!("{indent}{key} = {new_val}{pad}{comment}"))
}

/// The tuned file's text: `header` (comment lines) then `text` with each slot's value replaced.
/// Falls back to re-serializing the TOML (comments lost) when a line is of an unusual shape;
/// either way the result is checked to parse to a model with exactly these gains.
pub fn tuned_text(
    text: &str,
    header: &str,
    model: &Model,
    changes: &[(Slot, f64)],
) -> Result<String, String> {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut all = true;
    for (slot, value) in changes {
        let Slot::Esc { key, index } = slot else {
            all = false;
            continue;
        };
        let mut section = String::new();
        let mut done = false;
        for line in lines.iter_mut() {
            let t = line.trim();
            if t.starts_with('[') && !t.contains('=') {
                section = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
                continue;
            }
            if section == "esc" {
                if let Some(new) = edit_line(line, key, *index, *value) {
                    *line = new;
                    done = true;
                    break;
                }
            }
        }
        all &= done;
    }
    let body = if all {
        let mut b = lines.join("\n");
        b.push('\n');
        b
    } else {
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        for (slot, value) in changes {
            slot.set(&mut doc, model.n(), *value);
        }
        toml::to_string(&doc).map_err(|e| e.to_string())?
    };
    let out = format!("{header}{body}");
    let check = Model::parse(&out, &model.file, &model.name).map_err(|e| e.to_string())?;
    for (slot, value) in changes {
        let got = slot.value_in(&check);
        if got.to_bits() != value.to_bits() {
            return Err(format!(
                "the tuned file reads {got} where {value} was written (slot {slot:?})"
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_keep_their_comments() {
        assert_eq!(
            edit_line("omega = 50       # rad/s", "omega", None, 61.5).unwrap(),
            "omega = 61.5  # rad/s"
        );
        assert_eq!(
            edit_line("a = [0.3, 2]", "a", Some(1), 0.1).unwrap(),
            "a = [0.3, 0.1]"
        );
        assert!(edit_line("ak = 3", "a", None, 1.0).is_none());
    }
}
