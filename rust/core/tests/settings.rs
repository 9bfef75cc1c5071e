//! The declared settings of every config (the declarations live beside their structs; the
//! spec module that declares them knows none of them): defaults round-trip, out-of-range
//! values are refused, names are unique, an unknown name is answered with the allowed ones.

use a1posture_core::sim::SimConfig;
use a1posture_core::spec::{apply, Kind, Settings, Value};
use a1posture_core::task::{all_settings, TaskConfig};
use a1posture_core::Error;

#[test]
fn every_setting_round_trips_its_default_and_rejects_out_of_range_values() {
    let mut c = TaskConfig::default();
    for s in TaskConfig::settings() {
        let v = c.get(s.name).expect("declared settings can be read");
        assert!(c.set(s.name, &v).unwrap(), "{}", s.name);
        let bad = match s.kind {
            Kind::Float { max, .. } => Value::Float(max * 2.0 + 1.0),
            Kind::Int { max, .. } => Value::Int(max + 1),
            Kind::Bool => Value::Str("yes".into()),
            Kind::Choice(_) => Value::Str("no such thing".into()),
            Kind::Range { min, max } => Value::Range(max, min - 1.0),
        };
        let err = c.set(s.name, &bad).unwrap_err().to_string();
        assert!(err.contains(s.name), "{err}");
        assert_eq!(c.get(s.name), Some(v), "a rejected value changes nothing");
    }
}

#[test]
fn setting_names_are_unique_across_groups() {
    let all = all_settings();
    let mut names: Vec<_> = all.iter().map(|s| s.name).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), all.len());
}

#[test]
fn unknown_settings_are_named_with_the_allowed_ones() {
    let mut c = SimConfig::default();
    let err = apply(&mut c, &[("kpp".into(), Value::Float(1.0))]).unwrap_err();
    assert!(matches!(err, Error::UnknownSetting { ref name, .. } if name == "kpp"));
    assert!(err.to_string().contains("kp"));
}
