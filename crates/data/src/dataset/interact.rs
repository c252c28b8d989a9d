//! The InterAct / InterAct++ layout (SPEC 3.3):
//! `<root>/{bvhs or bvhs_retarget}/<date>_<actor>_<scenario>.bvh` and
//! `<root>/wav/<same>.wav`, 30 fps; the two people of a conversation share `<date>` and
//! `<scenario>`. Files that cannot be paired are reported with the reason. The split is a
//! seeded 8:2 split by conversation.

use super::source::{
    ClipSource, DatasetKind, PersonFiles, Scan, ScanError, Skipped, has_ext, list_dir, seeded_split,
};
use std::collections::BTreeMap;
use std::path::Path;

/// Scans an InterAct root (`bvhs_retarget/` is preferred over `bvhs/` when both exist).
pub fn scan_interact(root: &Path, seed: u64) -> Result<Scan, ScanError> {
    let kind = DatasetKind::Interact;
    if !root.is_dir() {
        return Err(ScanError::NoRoot {
            path: root.to_path_buf(),
            kind: "InterAct",
        });
    }
    let bvh_dir = ["bvhs_retarget", "bvhs"]
        .iter()
        .map(|d| root.join(d))
        .find(|d| d.is_dir())
        .ok_or_else(|| ScanError::WrongLayout {
            path: root.to_path_buf(),
            kind: "InterAct",
            expected: "a bvhs/ or bvhs_retarget/ folder and a wav/ folder".into(),
        })?;
    let wav_dir = root.join("wav");
    if !wav_dir.is_dir() {
        return Err(ScanError::WrongLayout {
            path: root.to_path_buf(),
            kind: "InterAct",
            expected: "a wav/ folder next to the BVH folder".into(),
        });
    }
    let mut scan = Scan::default();
    // (date, scenario) -> persons, in sorted file order.
    let mut groups: BTreeMap<(String, String), Vec<PersonFiles>> = BTreeMap::new();
    for bvh in list_dir(&bvh_dir)?
        .into_iter()
        .filter(|p| has_ext(p, "bvh"))
    {
        let stem = bvh
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_string();
        let parts: Vec<&str> = stem.splitn(3, '_').collect();
        if parts.len() != 3 || parts.iter().any(|p| p.is_empty()) {
            scan.skipped.push(Skipped {
                file: bvh,
                reason: "name does not follow <date>_<actor>_<scenario>".into(),
            });
            continue;
        }
        let wav = wav_dir.join(format!("{stem}.wav"));
        if !wav.is_file() {
            scan.skipped.push(Skipped {
                file: bvh,
                reason: format!("no audio: {} is missing", wav.display()),
            });
            continue;
        }
        let tokens = PersonFiles::tokens_next_to(&wav);
        groups
            .entry((parts[0].to_string(), parts[2].to_string()))
            .or_default()
            .push(PersonFiles {
                actor: parts[1].to_string(),
                bvh,
                wav,
                tokens,
            });
    }
    for wav in list_dir(&wav_dir)?
        .into_iter()
        .filter(|p| has_ext(p, "wav"))
    {
        let stem = wav.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
        if !bvh_dir.join(format!("{stem}.bvh")).is_file() {
            scan.skipped.push(Skipped {
                file: wav.clone(),
                reason: "no motion: the matching .bvh is missing".into(),
            });
        }
    }
    let mut pairs = Vec::new();
    for ((date, scenario), persons) in groups {
        match persons.len() {
            2 => pairs.push((format!("{date}_{scenario}"), persons)),
            1 => scan.skipped.extend(persons.into_iter().map(|p| Skipped {
                file: p.bvh,
                reason: format!(
                    "no partner: no other actor has date {date} and scenario {scenario}"
                ),
            })),
            n => scan.skipped.extend(persons.into_iter().map(|p| Skipped {
                file: p.bvh,
                reason: format!(
                    "{n} actors share date {date} and scenario {scenario}; a conversation has two"
                ),
            })),
        }
    }
    if pairs.is_empty() && scan.skipped.is_empty() {
        return Err(ScanError::WrongLayout {
            path: bvh_dir,
            kind: "InterAct",
            expected: "<date>_<actor>_<scenario>.bvh files".into(),
        });
    }
    let names: Vec<String> = pairs.iter().map(|(n, _)| n.clone()).collect();
    for ((name, persons), split) in pairs.into_iter().zip(seeded_split(&names, seed)) {
        scan.clips.push(ClipSource {
            name,
            kind,
            persons,
            split,
        });
    }
    Ok(scan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::source::tests::touch;

    #[test]
    fn pairs_by_date_and_scenario_and_reports_the_unpairable() {
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        for n in [
            "20240101_A01_s001",
            "20240101_A02_s001",
            "20240101_A01_s002",
            "20240102_A01_s001",
            "20240102_A02_s001",
            "20240102_A03_s001",
        ] {
            touch(&r.join(format!("bvhs/{n}.bvh")));
            touch(&r.join(format!("wav/{n}.wav")));
        }
        touch(&r.join("bvhs/badname.bvh"));
        touch(&r.join("bvhs/20240103_A01_s009.bvh")); // no wav
        let scan = scan_interact(r, 0).unwrap();
        assert_eq!(scan.clips.len(), 1);
        let c = &scan.clips[0];
        assert_eq!(c.name, "20240101_s001");
        assert_eq!(
            c.persons
                .iter()
                .map(|p| p.actor.as_str())
                .collect::<Vec<_>>(),
            ["A01", "A02"]
        );
        let reasons: Vec<&str> = scan.skipped.iter().map(|s| s.reason.as_str()).collect();
        assert_eq!(scan.skipped.len(), 6, "{reasons:?}");
        assert!(reasons.iter().any(|r| r.starts_with("no partner")));
        assert!(reasons.iter().filter(|r| r.starts_with("3 actors")).count() == 3);
        assert!(reasons.iter().any(|r| r.starts_with("no audio")));
        assert!(
            reasons
                .iter()
                .any(|r| r.starts_with("name does not follow"))
        );
    }

    #[test]
    fn wrong_roots_are_clear_errors() {
        let d = tempfile::tempdir().unwrap();
        let err = scan_interact(d.path(), 0).unwrap_err().to_string();
        assert!(err.contains("bvhs/") && err.contains("InterAct"), "{err}");
    }
}
