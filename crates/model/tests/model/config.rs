//! Model configs are serde structs: defaults for omitted keys, unknown keys rejected by name.

use dyad_model::{
    ConditionTokens, DiffusionConfig, LossWeights, MotionDenoiserConfig, TrajectoryModelConfig,
};

#[test]
fn partial_toml_takes_defaults_and_typed_ablation_switches() {
    let config: MotionDenoiserConfig = toml::from_str(
        "partner_motion = false\ncondition_tokens = \"merged\"\n[transformer]\nd_model = 256\n",
    )
    .unwrap();
    assert!(!config.partner_motion && config.trajectory && config.partner_speech);
    assert_eq!(config.condition_tokens, ConditionTokens::Merged);
    assert_eq!(config.transformer.d_model, 256);
    assert_eq!(
        config.transformer.d_ff, 1024,
        "omitted keys keep their defaults"
    );
    assert_eq!((config.past_frames, config.future_frames), (10, 45));

    let diffusion: DiffusionConfig = toml::from_str("").unwrap();
    assert_eq!(diffusion, DiffusionConfig::default());
    let weights: LossWeights = toml::from_str("foot = 0.0").unwrap();
    assert_eq!((weights.pos, weights.vel, weights.foot), (0.2, 0.5, 0.0));
    let trajectory: TrajectoryModelConfig = toml::from_str("past_frames = 5").unwrap();
    assert_eq!(trajectory.past_frames, 5);
}

#[test]
fn unknown_keys_are_errors_that_name_the_key() {
    let err = toml::from_str::<MotionDenoiserConfig>("partner_motoin = false").unwrap_err();
    assert!(err.to_string().contains("partner_motoin"), "{err}");
    let err = toml::from_str::<MotionDenoiserConfig>("[transformer]\nheads = 8").unwrap_err();
    assert!(err.to_string().contains("heads"), "{err}");
    let err = toml::from_str::<MotionDenoiserConfig>("condition_tokens = \"single\"").unwrap_err();
    assert!(err.to_string().contains("single"), "{err}");
}
