//! Property tests: fault profiles stay within their definition, and the YAML
//! emitter round-trips any matrix.

use proptest::prelude::*;
use uio_fdi::scenario::{FaultSpec, Profile, ScenarioFile, Shape};

fn spec(shape: Shape, magnitude: f64, start: f64, len: f64) -> FaultSpec {
    FaultSpec {
        sensor: 2,
        magnitude,
        start,
        end: Some(start + len),
        shape,
        rate: matches!(shape, Shape::Drift).then_some(0.05),
        rise_time: matches!(shape, Shape::Ramp).then_some(2.0),
        period: matches!(shape, Shape::Intermittent).then_some(1.5),
        duty: matches!(shape, Shape::Intermittent).then_some(0.3),
    }
}

fn validated(f: FaultSpec) -> uio_fdi::scenario::Fault {
    let file = ScenarioFile {
        spec: "x".into(),
        duration: 100.0,
        seed: 0,
        noise_variance: vec![0.0; 4],
        faults: vec![f],
        disturbances: vec![],
        faults_in_loop: true,
        substeps: 10,
        edges: Default::default(),
        initial_state: vec![0.0; 4],
        truth: Default::default(),
        truth_scale: Default::default(),
        reference: None,
        family: None,
        changes: vec![],
    };
    let plant =
        uio_fdi::spec::DesignSpec::load(std::path::Path::new("designs/manipulator-2dof.yaml"))
            .unwrap()
            .plant;
    file.validate(plant, "s.yaml".as_ref(), "x".into())
        .unwrap()
        .faults[0]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn fault_values_respect_their_shape(
        m in -1.0f64..1.0, start in 0.0f64..50.0, len in 0.1f64..40.0, t in 0.0f64..100.0,
        shape in prop_oneof![Just(Shape::Step), Just(Shape::Ramp), Just(Shape::Intermittent), Just(Shape::Drift)],
    ) {
        let f = validated(spec(shape, m, start, len));
        let v = f.value(t);
        if t < start || t >= start + len {
            prop_assert_eq!(v, 0.0);
        } else {
            match f.profile {
                Profile::Step => prop_assert_eq!(v, m),
                Profile::Ramp { .. } => prop_assert!(v.abs() <= m.abs() && v * m >= 0.0),
                Profile::Intermittent { .. } => prop_assert!(v == 0.0 || v == m),
                Profile::Drift { slope } => prop_assert!((v - slope * (t - start)).abs() < 1e-12),
            }
        }
    }

    #[test]
    fn yaml_matrices_round_trip(rows in prop::collection::vec(prop::collection::vec(-1e6f64..1e6, 3), 1..6)) {
        let text = uio_fdi::files::to_yaml(&std::collections::BTreeMap::from([("M", rows.clone())])).unwrap();
        let back: std::collections::BTreeMap<String, Vec<Vec<f64>>> = serde_yaml::from_str(&text).unwrap();
        prop_assert_eq!(&back["M"], &rows);
    }
}
