//! The shipped experiment configs: base.toml is the built-in default, every other file loads,
//! and the ablations change exactly their switch.

use dyad_data::dataset::NormalisationMode;
use dyad_model::ConditionTokens;
use dyad_train::ExperimentConfig;
use dyad_train::config::load;

use crate::common::experiments;

#[test]
fn base_toml_is_the_built_in_default() {
    let (cfg, source) = load(&experiments().join("base.toml"), &[]).unwrap();
    assert_eq!(cfg, ExperimentConfig::default());
    assert_eq!(source.files.len(), 1);
}

#[test]
fn paper_tiny_and_every_ablation_load() {
    let (paper, _) = load(&experiments().join("paper.toml"), &[]).unwrap();
    assert_eq!(
        (
            paper.train.batch_size,
            paper.train.lr,
            paper.diffusion.steps,
            paper.model.transformer.d_model
        ),
        (1024, 5e-4, 8, 512)
    );
    assert_eq!(
        paper
            .data
            .sources
            .iter()
            .map(|s| s.weight)
            .collect::<Vec<_>>(),
        vec![0.7, 0.3]
    );
    let (tiny, _) = load(&experiments().join("tiny.toml"), &[]).unwrap();
    assert_eq!(tiny.data.sources.len(), 2);
    let ablation = |name: &str| {
        load(
            &experiments().join("ablations").join(format!("{name}.toml")),
            &[],
        )
        .unwrap()
        .0
    };
    let expect = |mut c: ExperimentConfig, name: &str| {
        c.experiment.name = name.into();
        c
    };
    assert_eq!(
        ablation("wo_ref_mot"),
        expect(
            ExperimentConfig {
                model: dyad_train::config::MotionModelSection {
                    partner_motion: false,
                    ..paper.model.clone()
                },
                ..paper.clone()
            },
            "wo_ref_mot"
        )
    );
    assert!(!ablation("wo_traj").model.trajectory);
    assert_eq!(
        ablation("wo_sct").model.condition_tokens,
        ConditionTokens::Merged
    );
    assert!(!ablation("wo_partner_speech").model.partner_speech);
    assert_eq!(
        ablation("wo_alternant").data.window.normalisation,
        NormalisationMode::SelfPrimary
    );
    let no_beat = ablation("no_beat");
    assert_eq!(no_beat.data.sources.len(), 1);
    assert_eq!(no_beat.train, paper.train);
}
