//! Skeleton profiles: which joint of a BVH rig is which semantic [`BodyPart`], and how tall the rig is.
//!
//! Joints are recognised by name, after normalising it (the part after the last `:` — so
//! `mixamorig:LeftArm` is `LeftArm` —, lower case, without `_ - . ` and without a leading `mixamorig`,
//! `bip01`/`bip001` or `def`). Each part has candidate names in priority order; the first one the rig
//! has wins. The conventions recognised:
//!
//! | part | Daz/Poser (CMU salsa) | CMU/MotionBuilder (CMU 131) | Mixamo | others |
//! |---|---|---|---|---|
//! | pelvis | `hip` | `Hips` | `Hips` | `pelvis` |
//! | spine | `abdomen` | `LowerBack` | `Spine` | `spine_01` |
//! | chest | `chest` | `Chest` | `Spine2`, `Spine1`, `Chest` | `spine_03` |
//! | neck | `neck` | `Neck` | `Neck` | `neck_01` |
//! | head | `head` | `Head` | `Head` | |
//! | upper arm (shoulder joint) | `lShldr` | `LeftShoulder` | `LeftArm` | `upperarm_l`, `L UpperArm` |
//! | forearm (elbow) | `lForeArm` | `LeftElbow` | `LeftForeArm` | `lowerarm_l` |
//! | hand (wrist) | `lHand` | `LeftWrist` | `LeftHand` | `hand_l` |
//! | thigh (hip joint) | `lThigh` | `LeftHip` | `LeftUpLeg` | `thigh_l` |
//! | shin (knee) | `lShin` | `LeftKnee` | `LeftLeg` | `calf_l`, `L Calf` |
//! | foot (ankle) | `lFoot` | `LeftAnkle` | `LeftFoot` | `foot_l` |
//!
//! Mixamo's `LeftShoulder` is the collar bone and CMU's is the shoulder joint: `LeftArm` is tried
//! before `LeftShoulder`, so each rig gets its own meaning. Any other rig maps through an override
//! table (`[skeleton]` in `library.toml`, or [`crate::mocap::AnalyzeOptions::skeleton`]) from
//! snake-case part names (`left_upper_arm = "L_Shoulder"`) to joint names.

use super::bvh::Bvh;
use super::BodyPart;
use std::collections::BTreeMap;

/// Body part → joint name overrides (exact BVH names, or names equal after normalising).
pub type SkeletonOverrides = BTreeMap<BodyPart, String>;

/// The mapping of one rig onto the body parts.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonProfile {
    /// The BVH joint of each body part, indexed by [`BodyPart::index`].
    pub joints: [usize; BodyPart::COUNT],
    /// File units per body height (the rest pose's vertical extent, end sites included).
    pub height: f32,
}

/// Why a rig could not be mapped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    #[error("no joint found for body part(s) {}: name them in a [skeleton] override table (e.g. `{} = \"JointName\"`); joints in the file: {}", list(missing), snake(missing[0]), joints.join(", "))]
    Missing {
        missing: Vec<BodyPart>,
        joints: Vec<String>,
    },
    #[error("the skeleton override maps `{}` to joint `{joint}`, which the file does not have", snake(*part))]
    OverrideNotFound { part: BodyPart, joint: String },
    #[error("the rest pose has no height (all joints at the same height): cannot normalise units")]
    NoHeight,
}

fn snake(p: BodyPart) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

fn list(parts: &[BodyPart]) -> String {
    parts
        .iter()
        .map(|p| snake(*p))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The normalised form of a joint name used for matching.
pub fn normalise(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    let mut s: String = base
        .chars()
        .filter(|c| !matches!(c, '_' | '-' | '.' | ' '))
        .flat_map(char::to_lowercase)
        .collect();
    for prefix in ["mixamorig", "bip001", "bip01", "def"] {
        if let Some(rest) = s.strip_prefix(prefix) {
            if !rest.is_empty() {
                s = rest.to_string();
                break;
            }
        }
    }
    s
}

/// Candidate normalised names of a body part, best first.
pub fn candidates(part: BodyPart) -> Vec<String> {
    use BodyPart::*;
    let fixed = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // `{s}` is the short side letter (l/r), `{side}` the word (left/right).
    let sided = |left: bool, v: &[&str]| {
        let (s, side) = if left { ("l", "left") } else { ("r", "right") };
        v.iter()
            .map(|t| t.replace("{side}", side).replace("{s}", s))
            .collect::<Vec<_>>()
    };
    match part {
        Pelvis => fixed(&["hips", "hip", "pelvis"]),
        Spine => fixed(&[
            "spine",
            "abdomen",
            "abdomenlower",
            "lowerback",
            "spine01",
            "spine1",
        ]),
        Chest => fixed(&[
            "chest",
            "spine2",
            "spine1",
            "chestlower",
            "upperchest",
            "chestupper",
            "spine03",
            "spine3",
        ]),
        Neck => fixed(&["neck", "neck1", "neck01", "lowerneck", "necklower"]),
        Head => fixed(&["head"]),
        LeftUpperArm | RightUpperArm => sided(
            part == LeftUpperArm,
            &[
                "{s}shldr",
                "{side}arm",
                "{side}upperarm",
                "{s}upperarm",
                "upperarm{s}",
                "{s}shldrbend",
                "{side}shoulder",
                "{s}shoulder",
            ],
        ),
        LeftForearm | RightForearm => sided(
            part == LeftForearm,
            &[
                "{s}forearm",
                "{side}forearm",
                "{side}elbow",
                "{s}elbow",
                "lowerarm{s}",
                "{side}lowerarm",
                "{s}forearmbend",
            ],
        ),
        LeftHand | RightHand => sided(
            part == LeftHand,
            &[
                "{s}hand",
                "{side}hand",
                "{side}wrist",
                "{s}wrist",
                "hand{s}",
            ],
        ),
        LeftThigh | RightThigh => sided(
            part == LeftThigh,
            &[
                "{s}thigh",
                "{side}upleg",
                "{side}thigh",
                "{side}hip",
                "{s}hip",
                "thigh{s}",
                "{side}upperleg",
                "{s}thighbend",
            ],
        ),
        LeftShin | RightShin => sided(
            part == LeftShin,
            &[
                "{s}shin",
                "{side}leg",
                "{side}knee",
                "{s}knee",
                "{side}shin",
                "{s}calf",
                "calf{s}",
                "{side}lowerleg",
            ],
        ),
        LeftFoot | RightFoot => sided(
            part == LeftFoot,
            &[
                "{s}foot",
                "{side}foot",
                "{side}ankle",
                "{s}ankle",
                "foot{s}",
            ],
        ),
    }
}

impl SkeletonProfile {
    /// Maps a rig's joints onto the body parts, overrides first, then by name.
    pub fn detect(
        bvh: &Bvh,
        overrides: &SkeletonOverrides,
    ) -> Result<SkeletonProfile, ProfileError> {
        let norm: Vec<String> = bvh.joints.iter().map(|j| normalise(&j.name)).collect();
        let mut joints = [0usize; BodyPart::COUNT];
        let mut missing = Vec::new();
        for part in BodyPart::ALL {
            let found = if let Some(name) = overrides.get(&part) {
                let hit = bvh.joint_index(name).or_else(|| {
                    let n = normalise(name);
                    norm.iter().position(|x| *x == n)
                });
                Some(hit.ok_or(ProfileError::OverrideNotFound {
                    part,
                    joint: name.clone(),
                })?)
            } else {
                candidates(part)
                    .iter()
                    .find_map(|c| norm.iter().position(|x| x == c))
            };
            match found {
                Some(j) => joints[part.index()] = j,
                None => missing.push(part),
            }
        }
        if !missing.is_empty() {
            return Err(ProfileError::Missing {
                missing,
                joints: bvh.joints.iter().map(|j| j.name.clone()).collect(),
            });
        }
        let height = rest_height(bvh);
        if !(height.is_finite() && height > 1e-9) {
            return Err(ProfileError::NoHeight);
        }
        Ok(SkeletonProfile { joints, height })
    }
}

/// Vertical extent of the rest pose (every joint and end site at its offsets), file units.
pub fn rest_height(bvh: &Bvh) -> f32 {
    let mut world = Vec::with_capacity(bvh.joints.len());
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for j in &bvh.joints {
        let p = j.parent.map_or(glam::Vec3::ZERO, |p: usize| world[p]) + j.offset;
        world.push(p);
        lo = lo.min(p.y);
        hi = hi.max(p.y);
        if let Some(e) = j.end_site {
            lo = lo.min(p.y + e.y);
            hi = hi.max(p.y + e.y);
        }
    }
    hi - lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_namespaces_case_and_separators() {
        assert_eq!(normalise("mixamorig:LeftUpLeg"), "leftupleg");
        assert_eq!(normalise("mixamorig_Left_Arm"), "leftarm");
        assert_eq!(normalise("Bip01 L UpperArm"), "lupperarm");
        assert_eq!(normalise("upperarm_l"), "upperarml");
        assert_eq!(normalise("rShldr"), "rshldr");
    }

    #[test]
    fn mixamo_shoulder_is_the_collar_but_cmu_shoulder_is_the_arm() {
        let arm = candidates(BodyPart::LeftUpperArm);
        let pos = |n: &str| arm.iter().position(|c| c == n).unwrap();
        assert!(pos("leftarm") < pos("leftshoulder"));
        assert!(candidates(BodyPart::RightShin).contains(&"rightleg".to_string()));
        assert!(candidates(BodyPart::RightShin).contains(&"rshin".to_string()));
    }
}
