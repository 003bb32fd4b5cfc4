//! Validation of the emulator's configuration.

use krc_emulator::{ConfigError, FaultConfig, KrcConfig, KrcEmulator, QualityThresholds, Schedule};

fn refused(config: KrcConfig) -> ConfigError {
    KrcEmulator::new(config).expect_err("configuration must be refused")
}

#[test]
fn cycle_time_must_be_1_to_100_ms() {
    for ms in [0, 101, 1000] {
        let err = refused(KrcConfig {
            cycle_time_ms: ms,
            ..KrcConfig::default()
        });
        assert_eq!(err, ConfigError::CycleTime(ms));
    }
    for ms in [1, 5, 100] {
        let config = KrcConfig {
            cycle_time_ms: ms,
            ..KrcConfig::default()
        };
        assert!(KrcEmulator::new(config).is_ok());
    }
}

#[test]
fn quality_levels_must_be_ordered() {
    let mut quality = QualityThresholds::default();
    quality.ok.min_answer_rate = 0.999;
    let err = refused(KrcConfig {
        quality,
        ..KrcConfig::default()
    });
    assert!(matches!(
        err,
        ConfigError::QualityNotOrdered {
            field: "min_answer_rate",
            better: "PERFECT",
            worse: "OK"
        }
    ));
    let mut quality = QualityThresholds::default();
    quality.bad.max_latency_cycles = f64::NAN;
    assert!(matches!(
        refused(KrcConfig {
            quality,
            ..KrcConfig::default()
        }),
        ConfigError::OutOfRange { .. }
    ));
}

#[test]
fn other_parameters_are_checked() {
    let mut initial = KrcConfig::default().initial_joints;
    initial[3] = 2.5;
    assert!(matches!(
        refused(KrcConfig {
            initial_joints: initial,
            ..KrcConfig::default()
        }),
        ConfigError::InitialJointOutsideLimits { joint: 4, .. }
    ));
    assert!(matches!(
        refused(KrcConfig {
            good_cycles_to_command: 0,
            ..KrcConfig::default()
        }),
        ConfigError::OutOfRange { .. }
    ));
    assert!(matches!(
        refused(KrcConfig {
            speed_cap_scale: 1.5,
            ..KrcConfig::default()
        }),
        ConfigError::OutOfRange {
            field: "speed_cap_scale",
            ..
        }
    ));
    let err = refused(KrcConfig {
        faults: FaultConfig {
            drop_answers: Schedule::Random { probability: 1.5 },
            ..FaultConfig::default()
        },
        ..KrcConfig::default()
    });
    assert_eq!(
        err.to_string(),
        "faults.drop_answers.probability = 1.5 is out of range: must be in [0, 1]"
    );
}
