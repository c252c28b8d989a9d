use super::*;

#[test]
fn defaults_are_valid_and_the_paper_values() {
    let c = ExperimentConfig::default();
    c.validate().unwrap();
    assert_eq!(
        (c.train.batch_size, c.train.lr, c.diffusion.steps),
        (1024, 5e-4, 8)
    );
    assert_eq!(c.model.transformer.d_model, 512);
    assert_eq!(c.train.partner_mask_probability, 0.15);
    assert_eq!(c.motion().past_frames, 10);
    assert_eq!(c.motion().future_frames, 45);
}

#[test]
fn out_of_range_values_name_their_key() {
    let mut c = ExperimentConfig::default();
    c.train.partner_mask_probability = 1.5;
    let err = c.validate().unwrap_err().to_string();
    assert!(err.contains("train.partner_mask_probability"), "{err}");
    let mut c = ExperimentConfig::default();
    c.model.transformer.n_heads = 3;
    let err = c.validate().unwrap_err().to_string();
    assert!(
        err.starts_with("invalid config value `model.transformer.n_heads`"),
        "{err}"
    );
    let mut c = ExperimentConfig::default();
    c.data.sources.clear();
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("data.sources")
    );
}

#[test]
fn the_resolved_toml_reads_back_equal() {
    let c = ExperimentConfig::default();
    let back: ExperimentConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
}

#[test]
fn speech_guidance_needs_the_own_speech_null_token() {
    let mut c = ExperimentConfig::default();
    c.inference.speech_guidance = 2.0;
    let err = c.validate().unwrap_err().to_string();
    assert!(
        err.contains("inference.speech_guidance") && err.contains("speech_mask_probability"),
        "{err}"
    );
    c.train.speech_mask_probability = 0.15;
    c.validate().unwrap();
    c.inference.speech_guidance = f32::NAN;
    let err = c.validate().unwrap_err().to_string();
    assert!(err.contains("inference.speech_guidance"), "{err}");
}

#[test]
fn past_noise_is_checked_and_refused_where_there_is_no_past() {
    let mut c = ExperimentConfig::default();
    c.train.past_noise = 0.1;
    c.validate().unwrap();
    c.train.past_noise = -0.1;
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("train.past_noise")
    );
    c.train.past_noise = 0.1;
    c.model.architecture = dyad_model::MotionArchitecture::SequenceSingle;
    (
        c.model.partner_motion,
        c.model.partner_speech,
        c.model.trajectory,
    ) = (false, false, false);
    let err = c.validate().unwrap_err().to_string();
    assert!(
        err.contains("train.past_noise") && err.contains("sequence"),
        "{err}"
    );
}
