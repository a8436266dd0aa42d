//! Writing calibration results into a copy of a robot file without disturbing the rest of it: the
//! file is edited as a TOML document (`toml_edit`), so comments, order and layout stay as written.

use thiserror::Error;

/// Why a robot file could not be edited.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EditError {
    #[error("not a TOML document: {0}")]
    Toml(#[from] toml_edit::TomlError),
    #[error("no [[joints]] array of tables in the file")]
    NoJoints,
    #[error("no [[joints]] entry named `{0}`")]
    NoJoint(String),
    #[error("no [{0}] table in the file")]
    NoTable(String),
}

/// What to set on one joint.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JointEdit {
    pub joint: String,
    pub zero_offset_ticks: i32,
    /// A new `direction`, when the guided check found the joint turning the other way.
    pub direction: Option<i8>,
}

/// `text` with `zero_offset_ticks` (and `direction` where given) set on each named joint; every
/// other byte of the file kept.
pub fn set_joints(text: &str, edits: &[JointEdit]) -> Result<String, EditError> {
    let mut doc: toml_edit::DocumentMut = text.parse()?;
    let joints = doc
        .get_mut("joints")
        .and_then(|j| j.as_array_of_tables_mut())
        .ok_or(EditError::NoJoints)?;
    for e in edits {
        let table = joints
            .iter_mut()
            .find(|t| t.get("name").and_then(|n| n.as_str()) == Some(e.joint.as_str()))
            .ok_or_else(|| EditError::NoJoint(e.joint.clone()))?;
        set_int(table, "zero_offset_ticks", e.zero_offset_ticks as i64);
        if let Some(d) = e.direction {
            set_int(table, "direction", d as i64);
        }
    }
    Ok(doc.to_string())
}

/// `text` with the top-level `key` set to `v` (added after the last top-level value when absent),
/// the comment after an existing value and every other byte of the file kept.
pub fn set_top_float(text: &str, key: &str, v: f64) -> Result<String, EditError> {
    let mut doc: toml_edit::DocumentMut = text.parse()?;
    set_value(doc.as_table_mut(), key, v);
    Ok(doc.to_string())
}

/// `text` with `key` of the table `[table]` set to `v` (the key added to the table when absent),
/// the comment after an existing value and every other byte of the file kept. A file without the
/// table is an error: a table added at the end could be taken for the last `[[joints]]`' own.
pub fn set_table_float(text: &str, table: &str, key: &str, v: f64) -> Result<String, EditError> {
    let mut doc: toml_edit::DocumentMut = text.parse()?;
    let Some(t) = doc.get_mut(table).and_then(|i| i.as_table_mut()) else {
        return Err(EditError::NoTable(table.to_string()));
    };
    set_value(t, key, v);
    Ok(doc.to_string())
}

/// Sets `key` to `v`, keeping the comment after an existing value.
fn set_int(table: &mut toml_edit::Table, key: &str, v: i64) {
    set_value(table, key, v);
}

/// Sets `key` to `v` (added when absent), keeping the comment after an existing value.
fn set_value(table: &mut toml_edit::Table, key: &str, v: impl Into<toml_edit::Value>) {
    let v = v.into();
    match table.get_mut(key).and_then(|i| i.as_value_mut()) {
        Some(old) => {
            let decor = old.decor().clone();
            *old = v;
            *old.decor_mut() = decor;
        }
        None => {
            table.insert(key, toml_edit::Item::Value(v));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"# a robot
name = "r"   # its name

[[joints]]               # axis 0 -1 0
name = "a"
id = 1
zero_offset_ticks = 3    # from the last calibration
rest_rad = 0.0

[[joints]]
name = "b"
id = 2
"#;

    #[test]
    fn sets_offsets_and_keeps_every_comment() {
        let out = set_joints(
            FILE,
            &[
                JointEdit {
                    joint: "a".into(),
                    zero_offset_ticks: -41,
                    direction: None,
                },
                JointEdit {
                    joint: "b".into(),
                    zero_offset_ticks: 7,
                    direction: Some(-1),
                },
            ],
        )
        .unwrap();
        for kept in [
            "# a robot",
            "# its name",
            "# axis 0 -1 0",
            "# from the last calibration",
            "rest_rad = 0.0",
        ] {
            assert!(out.contains(kept), "lost {kept:?}:\n{out}");
        }
        assert!(out.contains("zero_offset_ticks = -41"), "{out}");
        let v: toml::Value = toml::from_str(&out).unwrap();
        let joints = v["joints"].as_array().unwrap();
        assert_eq!(joints[0]["zero_offset_ticks"].as_integer(), Some(-41));
        assert_eq!(joints[1]["zero_offset_ticks"].as_integer(), Some(7));
        assert_eq!(joints[1]["direction"].as_integer(), Some(-1));
        assert_eq!(out.lines().count(), FILE.lines().count() + 2);
    }

    #[test]
    fn sets_a_top_level_number_and_keeps_its_comment() {
        let out = set_top_float(FILE, "name", 0.5).unwrap();
        assert!(out.contains("name = 0.5   # its name"), "{out}");
        let out = set_top_float(FILE, "tracking_lag_s", 0.061).unwrap();
        let doc: toml_edit::DocumentMut = out.parse().unwrap();
        assert_eq!(doc["tracking_lag_s"].as_float(), Some(0.061));
        assert!(
            out.starts_with("# a robot\nname = \"r\"   # its name\n"),
            "{out}"
        );
        assert!(
            out.contains("zero_offset_ticks = 3    # from the last calibration"),
            "{out}"
        );
    }

    #[test]
    fn sets_a_number_of_a_table_and_keeps_its_comment() {
        let file = "name = \"r\"\n\n[legs]\nmode = \"dance\"\nsupport_hip_roll_rad = 0.10    # the sag\n\n[[joints]]\nname = \"a\"\n";
        let out = set_table_float(file, "legs", "support_hip_roll_rad", 0.072).unwrap();
        assert!(
            out.contains("support_hip_roll_rad = 0.072    # the sag"),
            "{out}"
        );
        assert_eq!(out.lines().count(), file.lines().count());
        let out = set_table_float(file, "legs", "lean_rad", 0.15).unwrap();
        let doc: toml_edit::DocumentMut = out.parse().unwrap();
        assert_eq!(doc["legs"]["lean_rad"].as_float(), Some(0.15));
        assert!(doc["joints"][0].get("lean_rad").is_none(), "{out}");
        let e = set_table_float("name = \"r\"\n", "legs", "lean_rad", 0.1).unwrap_err();
        assert!(e.to_string().contains("[legs]"), "{e}");
    }

    #[test]
    fn an_unknown_joint_is_an_error() {
        let e = set_joints(
            FILE,
            &[JointEdit {
                joint: "zz".into(),
                zero_offset_ticks: 0,
                direction: None,
            }],
        )
        .unwrap_err();
        assert!(e.to_string().contains("`zz`"));
    }
}
