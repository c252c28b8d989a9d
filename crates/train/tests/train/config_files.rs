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
                model: dyad_model::MotionOptions {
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

#[test]
fn the_lda_baselines_load_as_sequence_models_and_dual_insists_on_pairs() {
    use dyad_model::MotionArchitecture;
    use dyad_train::ModelKind;
    let baseline = |name: &str, set: &[String]| {
        load(
            &experiments().join("baselines").join(format!("{name}.toml")),
            set,
        )
    };
    for (name, architecture) in [
        ("lda_single", MotionArchitecture::SequenceSingle),
        ("lda_dual", MotionArchitecture::SequenceDual),
        ("lda_single_tiny", MotionArchitecture::SequenceSingle),
        ("lda_dual_tiny", MotionArchitecture::SequenceDual),
    ] {
        let (c, _) = baseline(name, &[]).unwrap();
        c.validate().unwrap();
        assert_eq!(c.experiment.name, name);
        assert_eq!(c.motion().architecture, architecture, "{name}");
        assert_eq!(c.experiment.models, vec![ModelKind::Motion], "{name}");
        assert!(!c.model.trajectory && !c.model.partner_motion, "{name}");
        assert_eq!(
            c.model.partner_speech,
            architecture == MotionArchitecture::SequenceDual
        );
        assert_eq!(c.loss.smo, 0.0, "{name}: no past frame to be smooth with");
    }
    let (dual, _) = baseline("lda_dual", &[]).unwrap();
    assert_eq!(
        dual.model.transformer.d_model, 512,
        "the paper-size network"
    );
    let (tiny, _) = baseline("lda_dual_tiny", &[]).unwrap();
    assert_eq!(tiny.model.transformer.d_model, 64, "the tiny network");
    let err = baseline("lda_dual", &["data.sources.0.clips=all".into()])
        .and_then(|(c, _)| c.validate().map(|_| c))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("data.sources[0].clips") && err.contains("pairs"),
        "{err}"
    );
    let err = baseline("lda_single", &["model.trajectory=true".into()])
        .and_then(|(c, _)| c.validate().map(|_| c))
        .unwrap_err()
        .to_string();
    assert!(err.contains("model.trajectory"), "{err}");
}

#[test]
fn the_synthetic_benchmark_recipe_is_the_full_row_and_the_ablations_one_choice_from_it() {
    use dyad_model::Schedule;
    let synth = |name: &str| {
        load(
            &experiments().join("synth").join(format!("{name}.toml")),
            &[],
        )
        .unwrap()
        .0
    };
    let bench = synth("bench");
    bench.validate().unwrap();
    // The recipe of docs/training.md: standardised, Karras noise levels, the skip gate, the
    // aligned speech with 3 frames of context, the per-frame gate, x0
    // band-limited to 8 DCT bases, x0 smoothing 1.5 frames (8 on the slow columns), 2,500
    // steps.
    assert!(bench.model.standardise && bench.model.skip_gate && bench.model.aligned_speech);
    assert!(bench.model.frame_gate && bench.model.aligned_speech_context == 3);
    assert_eq!(bench.diffusion.schedule, Schedule::Karras);
    assert_eq!(
        (bench.diffusion.sigma_min, bench.diffusion.x0_smoothing),
        (0.01, 1.5)
    );
    assert_eq!(
        (
            bench.diffusion.x0_smoothing_slow,
            bench.diffusion.x0_dct_bases
        ),
        (8.0, 8)
    );
    assert_eq!(bench.train.max_steps, 2500);
    // The quickstart trains the same recipe on the tiny set for 800 steps.
    let (quick, _) = load(&experiments().join("quickstart.toml"), &[]).unwrap();
    quick.validate().unwrap();
    assert_eq!(
        (
            quick.model.clone(),
            quick.trajectory.clone(),
            quick.diffusion.clone()
        ),
        (
            bench.model.clone(),
            bench.trajectory.clone(),
            bench.diffusion.clone()
        )
    );
    assert_eq!(
        (quick.train.max_steps, quick.experiment.name.as_str()),
        (800, "tiny")
    );
    // The root on the control path, and a trajectory model that samples smooth paths.
    assert!(bench.model.root_from_trajectory);
    assert_eq!(
        (
            bench.trajectory.transformer.d_model,
            bench.trajectory.transformer.n_layers
        ),
        (64, 3)
    );
    let full = synth("full");
    let mut renamed = bench.clone();
    renamed.experiment.name = "synth_full".into();
    assert_eq!(full, renamed);
    let wo_traj = synth("wo_traj");
    assert!(!wo_traj.model.trajectory);
    assert!(!wo_traj.model.root_from_trajectory);
    assert_eq!(
        (wo_traj.diffusion, wo_traj.train),
        (full.diffusion.clone(), full.train.clone())
    );
    // The LDA baselines train on the same data for the same budget.
    for lda in ["lda_single", "lda_dual"] {
        let c = synth(lda);
        assert_eq!(c.train.max_steps, bench.train.max_steps, "{lda}");
        assert_eq!(c.train.batch_size, bench.train.batch_size, "{lda}");
        assert!(
            c.data
                .sources
                .iter()
                .all(|s| s.path == bench.data.sources[0].path),
            "{lda}"
        );
    }
}
