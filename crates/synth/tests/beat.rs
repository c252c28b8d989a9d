//! The BEAT-layout synthetic clips look like BEAT (75-joint rig, 120 fps, BEAT channel
//! layout, 16 kHz audio, `train_test_split.csv`) and retarget back onto the 65-joint rig
//! with the motion of the generator's Mixamo-space ground truth.

use dyad_data::bvh;
use dyad_data::bvh::Channel;
use dyad_data::motion::Motion;
use dyad_data::retarget::{JointMap, retarget};
use dyad_data::skeleton::Skeleton;
use dyad_synth::{SynthConfig, generate};

#[test]
fn beat_clips_parse_and_retarget_back_onto_the_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        pairs: 0,
        beat_clips: 2,
        beat_seconds: 3.0,
        beat_speakers: 1,
        ..SynthConfig::default()
    };
    let truth = generate(&cfg, dir.path(), &mut |_| {}).unwrap();
    assert_eq!(truth.beat.len(), 2);
    let csv = std::fs::read_to_string(dir.path().join("beat/train_test_split.csv")).unwrap();
    assert_eq!(csv, "id,type\n1_wayne_0_1_1,train\n1_wayne_0_2_2,test\n");
    for clip in &truth.beat {
        assert!(
            clip.person
                .bvh
                .starts_with(&format!("beat/{}/{}", clip.speaker_id, clip.clip)),
            "{}",
            clip.person.bvh
        );
        let file = bvh::read(&dir.path().join(&clip.person.bvh)).unwrap();
        assert_eq!(file.joints.len(), 75);
        assert!((file.fps() - 120.0).abs() < 1e-6);
        use Channel::*;
        assert_eq!(
            file.joints[0].channels,
            vec![
                Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation
            ]
        );
        assert!(
            file.joints[1..]
                .iter()
                .all(|j| j.channels == vec![Zrotation, Yrotation, Xrotation])
        );
        let beat = Motion::from_bvh(&file, 0.01).unwrap();
        assert_eq!(beat.num_frames(), clip.frames);
        let map = JointMap::detect(beat.skeleton()).unwrap();
        assert_eq!(map.name, "beat");
        let back = retarget(&beat, &map, &Skeleton::mixamo()).unwrap().motion;
        let gt =
            Motion::from_bvh(&bvh::read(&dir.path().join(&clip.truth_bvh)).unwrap(), 0.01).unwrap();
        assert_eq!(gt.skeleton().len(), 65);
        assert_eq!(gt.num_frames(), back.num_frames());
        let mut worst: f64 = 0.0;
        for f in 0..gt.num_frames() {
            let (a, b) = (gt.pose(f).positions, back.pose(f).positions);
            for j in 0..a.len() {
                worst = worst.max((a[j] - b[j]).norm());
            }
        }
        eprintln!(
            "{}: worst joint error after BEAT -> Mixamo: {:.4} mm",
            clip.clip,
            worst * 1000.0
        );
        assert!(worst < 0.02, "{}: {worst} m", clip.clip);

        let wav = hound::WavReader::open(dir.path().join(&clip.person.wav)).unwrap();
        let spec = wav.spec();
        assert_eq!(
            (spec.channels, spec.sample_rate, spec.bits_per_sample),
            (1, 16000, 16)
        );
        assert_eq!(wav.duration() as usize, clip.frames * 16000 / 120);
    }
}
