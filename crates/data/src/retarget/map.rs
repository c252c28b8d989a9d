//! Joint maps: which source joint drives each joint of the target rig.
//!
//! Built in: [`JointMap::mixamo`] (the 65-joint rig itself, with or without a `mixamorig:`
//! namespace), [`JointMap::beat`] (the BEAT/ZEGGS 75-joint rig) and [`JointMap::cmu`] (the CMU
//! 31-joint rig). User maps are TOML files:
//!
//! ```toml
//! # target joint (65-joint Mixamo name) = joint name in the source BVH
//! name = "my-rig"            # optional, shown in reports
//! [joints]
//! Hips = "pelvis"
//! Spine = "spine_01"
//! LeftUpLeg = "thigh_l"
//! ```
//!
//! Source names match exactly first, then ignoring case and any `namespace:` prefix.
//! Target joints left out of a map stay at rest.

use crate::skeleton::Skeleton;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Why a joint map cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read joint map {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("joint map {path} is not valid TOML for a map: {message}")]
    Toml { path: String, message: String },
    #[error(
        "joint map `{map}`: `{target}` is not a joint of the target rig (known joints: {known})"
    )]
    UnknownTarget {
        map: String,
        target: String,
        known: String,
    },
    #[error("joint map `{map}`: source joint(s) not found in the source skeleton: {missing}")]
    MissingSource { map: String, missing: String },
    #[error(
        "joint map `{map}`: source joint `{source_joint}` drives both `{first}` and `{second}`"
    )]
    DuplicateSource {
        map: String,
        source_joint: String,
        first: String,
        second: String,
    },
    #[error("joint map `{map}` must map the root `{root}`")]
    NoRoot { map: String, root: String },
    #[error(
        "no built-in joint map fits this skeleton ({count} joints; best was `{best}` with {best_hits} of its joints found); \
         unmatched source joints: {unmatched}.\n\
         Write a map TOML that names the source joint for each rig joint, e.g.\n  [joints]\n  Hips = \"<your root joint>\"\n  Spine = \"...\"\n  LeftUpLeg = \"...\"\n\
         and pass it with --map <file.toml> (the 65 rig joint names are listed by `dyad inspect` on any retargeted file)"
    )]
    UnknownSkeleton {
        count: usize,
        best: String,
        best_hits: usize,
        unmatched: String,
    },
}

/// A map from target joint names to source joint names.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    pub name: String,
    /// `(target, source)` pairs.
    pub pairs: Vec<(String, String)>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    name: Option<String>,
    joints: BTreeMap<String, String>,
}

/// Joints every built-in map must find for it to be chosen automatically.
const CORE: [&str; 13] = [
    "Hips",
    "Spine",
    "Head",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "LeftArm",
    "LeftForeArm",
    "RightArm",
    "RightForeArm",
];

/// Lower-cased name without any `namespace:` prefix.
fn normalise(name: &str) -> String {
    name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase()
}

/// Finds a source joint by exact name, then by normalised name.
pub(crate) fn resolve(source: &Skeleton, name: &str) -> Option<usize> {
    source.index_of(name).or_else(|| {
        let want = normalise(name);
        source.names().position(|n| normalise(n) == want)
    })
}

fn identity_pairs(names: &[&str]) -> Vec<(String, String)> {
    names
        .iter()
        .map(|n| (n.to_string(), n.to_string()))
        .collect()
}

impl JointMap {
    /// The 65-joint rig onto itself (names match with or without `mixamorig:`).
    pub fn mixamo() -> JointMap {
        let rig = Skeleton::mixamo();
        let names: Vec<&str> = rig.names().collect();
        JointMap {
            name: "mixamo".into(),
            pairs: identity_pairs(&names),
        }
    }

    /// The BEAT / ZEGGS 75-joint rig (SPEC 3.1). Its spine `Spine Spine1 Spine2 Spine3 Neck
    /// Neck1` lands on `Spine Spine1 Spine2 Neck` by the mapped joints (BEAT `Spine3`, where
    /// the shoulders branch, drives Mixamo `Spine2`; `Spine2` and `Neck1` are folded in);
    /// the twist-end joints (`*End`) have no counterpart.
    pub fn beat() -> JointMap {
        let mut pairs = identity_pairs(&["Hips", "Spine", "Spine1", "Neck", "Head"]);
        pairs.push(("Spine2".into(), "Spine3".into()));
        pairs.push(("HeadTop_End".into(), "HeadEnd".into()));
        for side in ["Left", "Right"] {
            for j in [
                "Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase",
            ] {
                pairs.push((format!("{side}{j}"), format!("{side}{j}")));
            }
            pairs.push((format!("{side}Toe_End"), format!("{side}ToeBaseEnd")));
            for finger in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
                for k in 1..=4 {
                    pairs.push((
                        format!("{side}Hand{finger}{k}"),
                        format!("{side}Hand{finger}{k}"),
                    ));
                }
            }
        }
        JointMap {
            name: "beat".into(),
            pairs,
        }
    }

    /// The CMU 31-joint rig (the common BVH conversion: `LowerBack Spine Spine1 Neck Neck1`,
    /// hip joints `LHipJoint`/`RHipJoint`, no fingers beyond stubs). Fingers stay at rest.
    pub fn cmu() -> JointMap {
        let mut pairs = identity_pairs(&["Hips", "Neck", "Head"]);
        pairs.push(("Spine".into(), "LowerBack".into()));
        pairs.push(("Spine1".into(), "Spine".into()));
        pairs.push(("Spine2".into(), "Spine1".into()));
        for side in ["Left", "Right"] {
            for j in [
                "Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase",
            ] {
                pairs.push((format!("{side}{j}"), format!("{side}{j}")));
            }
        }
        JointMap {
            name: "cmu".into(),
            pairs,
        }
    }

    pub fn builtins() -> Vec<JointMap> {
        vec![JointMap::mixamo(), JointMap::beat(), JointMap::cmu()]
    }

    /// A built-in map by name (`mixamo`, `beat`, `zeggs`, `cmu`).
    pub fn builtin(name: &str) -> Option<JointMap> {
        match name.to_ascii_lowercase().as_str() {
            "mixamo" => Some(JointMap::mixamo()),
            "beat" | "zeggs" => Some(JointMap::beat()),
            "cmu" => Some(JointMap::cmu()),
            _ => None,
        }
    }

    /// Parses a user map (see the module docs); `origin` names the file in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<JointMap, MapError> {
        let file: MapFile = toml::from_str(text).map_err(|e| MapError::Toml {
            path: origin.to_string(),
            message: dyad_fs::toml_error::one_line(text, &e),
        })?;
        Ok(JointMap {
            name: file.name.unwrap_or_else(|| origin.to_string()),
            pairs: file.joints.into_iter().collect(),
        })
    }

    pub fn load(path: &Path) -> Result<JointMap, MapError> {
        let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
            path: path.display().to_string(),
            source,
        })?;
        JointMap::from_toml(&text, &path.display().to_string())
    }

    /// The TOML form of this map (what [`JointMap::from_toml`] reads).
    pub fn to_toml(&self) -> String {
        let mut out = format!(
            "# target joint = source joint\nname = {:?}\n\n[joints]\n",
            self.name
        );
        for (t, s) in &self.pairs {
            out.push_str(&format!("{t} = {s:?}\n"));
        }
        out
    }

    /// Picks the built-in map that finds the most of its joints in `source`, provided it finds
    /// all core body joints; keeps only the pairs whose source joint exists.
    pub fn detect(source: &Skeleton) -> Result<JointMap, MapError> {
        let mut best: Option<(usize, JointMap)> = None;
        let mut best_any = ("none".to_string(), 0);
        for map in JointMap::builtins() {
            let found: Vec<(String, String)> = map
                .pairs
                .iter()
                .filter(|(_, s)| resolve(source, s).is_some())
                .cloned()
                .collect();
            if found.len() > best_any.1 {
                best_any = (map.name.clone(), found.len());
            }
            let core_ok = CORE.iter().all(|c| found.iter().any(|(t, _)| t == c));
            if core_ok && best.as_ref().is_none_or(|(n, _)| found.len() > *n) {
                best = Some((
                    found.len(),
                    JointMap {
                        name: map.name.clone(),
                        pairs: found,
                    },
                ));
            }
        }
        best.map(|(_, m)| m).ok_or_else(|| {
            let known: Vec<String> = JointMap::builtins()
                .iter()
                .flat_map(|m| m.pairs.iter().map(|(_, s)| normalise(s)))
                .collect();
            let unmatched: Vec<&str> = source
                .names()
                .filter(|n| !known.contains(&normalise(n)))
                .collect();
            MapError::UnknownSkeleton {
                count: source.len(),
                best: best_any.0,
                best_hits: best_any.1,
                unmatched: if unmatched.is_empty() {
                    "(none; the core body joints are missing)".into()
                } else {
                    unmatched.join(", ")
                },
            }
        })
    }

    /// Resolves names to indices: `result[target_joint] = Some(source_joint)`.
    pub fn resolve(
        &self,
        source: &Skeleton,
        target: &Skeleton,
    ) -> Result<Vec<Option<usize>>, MapError> {
        let mut out = vec![None; target.len()];
        let mut missing = Vec::new();
        let mut used: HashMap<usize, &str> = HashMap::new();
        for (t, s) in &self.pairs {
            let Some(ti) = target.index_of(t) else {
                return Err(MapError::UnknownTarget {
                    map: self.name.clone(),
                    target: t.clone(),
                    known: target.names().collect::<Vec<_>>().join(", "),
                });
            };
            match resolve(source, s) {
                Some(si) => {
                    if let Some(first) = used.insert(si, t) {
                        return Err(MapError::DuplicateSource {
                            map: self.name.clone(),
                            source_joint: s.clone(),
                            first: first.to_string(),
                            second: t.clone(),
                        });
                    }
                    out[ti] = Some(si);
                }
                None => missing.push(s.as_str()),
            }
        }
        if !missing.is_empty() {
            return Err(MapError::MissingSource {
                map: self.name.clone(),
                missing: missing.join(", "),
            });
        }
        if out[0].is_none() {
            return Err(MapError::NoRoot {
                map: self.name.clone(),
                root: target.name(0).to_string(),
            });
        }
        Ok(out)
    }

    /// The map read the other way (source names become targets), for retargeting from the
    /// 65-joint rig onto another rig.
    pub fn inverted(&self) -> JointMap {
        JointMap {
            name: format!("{}-inverted", self.name),
            pairs: self
                .pairs
                .iter()
                .map(|(t, s)| (s.clone(), t.clone()))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Joint;

    #[test]
    fn builtin_maps_name_real_rig_joints() {
        let rig = Skeleton::mixamo();
        for map in JointMap::builtins() {
            for (t, _) in &map.pairs {
                assert!(rig.index_of(t).is_some(), "{}: {t}", map.name);
            }
        }
        assert_eq!(JointMap::mixamo().pairs.len(), 65);
    }

    #[test]
    fn detects_mixamo_with_and_without_namespace() {
        let rig = Skeleton::mixamo();
        assert_eq!(JointMap::detect(&rig).unwrap().name, "mixamo");
        let prefixed: Vec<Joint> = rig
            .joints()
            .iter()
            .map(|j| Joint {
                name: format!("mixamorig:{}", j.name),
                ..j.clone()
            })
            .collect();
        let prefixed = Skeleton::new(prefixed).unwrap();
        let map = JointMap::detect(&prefixed).unwrap();
        assert_eq!(map.name, "mixamo");
        let idx = map.resolve(&prefixed, &rig).unwrap();
        assert!(idx.iter().enumerate().all(|(i, s)| *s == Some(i)));
    }

    #[test]
    fn unknown_skeleton_error_lists_unmatched_joints_and_how_to_map() {
        let joints = vec![
            Joint {
                name: "pelvis".into(),
                parent: None,
                offset: Default::default(),
            },
            Joint {
                name: "thigh_l".into(),
                parent: Some(0),
                offset: Default::default(),
            },
        ];
        let err = JointMap::detect(&Skeleton::new(joints).unwrap())
            .unwrap_err()
            .to_string();
        assert!(err.contains("pelvis") && err.contains("thigh_l"), "{err}");
        assert!(err.contains("[joints]") && err.contains("--map"), "{err}");
    }

    #[test]
    fn toml_maps_round_trip_and_report_bad_keys() {
        let map = JointMap::beat();
        let back = JointMap::from_toml(&map.to_toml(), "x.toml").unwrap();
        assert_eq!(back.name, "beat");
        let mut a = back.pairs.clone();
        let mut b = map.pairs.clone();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        let err = JointMap::from_toml("nmae = \"x\"\n[joints]\nHips = \"a\"\n", "typo.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("typo.toml") && err.contains("nmae"), "{err}");
        let rig = Skeleton::mixamo();
        let bad = JointMap::from_toml("[joints]\nHipz = \"Hips\"\n", "m.toml").unwrap();
        assert!(matches!(
            bad.resolve(&rig, &rig),
            Err(MapError::UnknownTarget { .. })
        ));
        let missing = JointMap::from_toml("[joints]\nHips = \"Pelvis\"\n", "m.toml").unwrap();
        assert!(matches!(
            missing.resolve(&rig, &rig),
            Err(MapError::MissingSource { .. })
        ));
        let dup =
            JointMap::from_toml("[joints]\nHips = \"Hips\"\nSpine = \"Hips\"\n", "m.toml").unwrap();
        assert!(matches!(
            dup.resolve(&rig, &rig),
            Err(MapError::DuplicateSource { .. })
        ));
        let noroot = JointMap::from_toml("[joints]\nSpine = \"Spine\"\n", "m.toml").unwrap();
        assert!(matches!(
            noroot.resolve(&rig, &rig),
            Err(MapError::NoRoot { .. })
        ));
    }
}
