//! Program plants (SPEC §8.4): a pendulum written as a program, against its
//! closed forms; every malformed part of a program is an error naming it.

use pml_core::{
    simulate, AnyController, AnyPlant, ControllerVariant, HarmonicSegment, Integrator,
    PathReference, ProgramPlant, SimOptions, Status,
};
use serde_json::{json, Value};

/// θ̇ = ω, ω̇ = −(g/l) sin θ + μ, output θ (r = 2); atom a0 = sin θ over θ.
fn pendulum() -> Value {
    json!({
        "format": "pmlrs-program", "version": 2, "name": "pendulum",
        "state_names": ["theta", "omega"], "input_names": ["mu"], "output_names": ["theta"],
        "physical_input_names": ["torque"], "actuation": [["input", 0]], "parameter_names": ["g_over_l"], "parameters": [9.81],
        "relative_degrees": [2], "position_outputs": [0], "metric_outputs": [],
        "coordinates": [{"name": "theta", "state": 0,
                         "vertices": (0..=12).map(|i| -std::f64::consts::PI + i as f64 * std::f64::consts::PI / 6.0).collect::<Vec<_>>(),
                         "boundary": ["periodic", std::f64::consts::TAU]}],
        "atoms": [{"name": "a0", "expression": "sin(theta)", "coordinates": [0], "channels": [[]]}],
        "tapes": {
            // [ω, −g/l sin θ + μ]
            "rhs": {"ops": [["x", 1], ["x", 0], ["sin", 1], ["p", 0], ["mul", 3, 2], ["neg", 4], ["u", 0], ["add", 5, 6]],
                    "outputs": [0, 7]},
            "output": {"ops": [["x", 0]], "outputs": [0]},
            "physical_inputs": {"ops": [["u", 0]], "outputs": [0]},
            "channels": {"ops": [["x", 0], ["sin", 0]], "outputs": [1]},
            // η = (θ, ω), b = −g/l a0, A = 1
            "lie": {"ops": [["x", 0], ["x", 1], ["c", 0], ["p", 0], ["mul", 3, 2], ["neg", 4], ["const", 1.0]],
                    "outputs": [0, 1, 5, 6]}
        }
    })
}

fn plant() -> AnyPlant {
    AnyPlant::new(ProgramPlant::from_json(&pendulum().to_string()).unwrap())
}

#[test]
fn the_program_describes_and_evaluates_the_pendulum() {
    let plant = plant();
    assert_eq!(plant.name(), "pendulum");
    assert_eq!(plant.state_names(), ["theta", "omega"]);
    assert_eq!(plant.parameters(), vec![("g_over_l", 9.81)]);
    let mut dx = [0.0; 2];
    plant.rhs(&[0.3, -1.0], &[0.5], &mut dx).unwrap();
    assert_eq!(dx, [-1.0, -(9.81 * 0.3f64.sin()) + 0.5]);
    let exact = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
    let terms = exact.lie_terms(&[0.3, -1.0]).unwrap();
    assert_eq!(terms.derivatives, vec![vec![0.3, -1.0]]);
    assert_eq!(terms.drift, vec![-(9.81 * 0.3f64.sin())]);
    assert_eq!(terms.decoupling, vec![1.0]);
    // cell-wise: a0 is the PML model of sin on the 13 vertices; at a vertex it is exact
    let pml = AnyController::new(&plant, ControllerVariant::PmlCellwise, None, None).unwrap();
    let at_vertex = pml.lie_terms(&[std::f64::consts::FRAC_PI_6, 0.0]).unwrap();
    assert!((at_vertex.drift[0] + 9.81 * 0.5).abs() < 1e-12);
    let between = pml.lie_terms(&[0.25, 0.0]).unwrap();
    let secant = 0.5 * 0.25 / std::f64::consts::FRAC_PI_6;
    assert!(
        (between.drift[0] + 9.81 * secant).abs() < 1e-12,
        "{:?}",
        between.drift
    );
}

#[test]
fn the_exact_loop_tracks_with_the_lqr_error_dynamics() {
    // reference θ_r = 0.2 sin t; e(0) = (0.1, 0): e'' + √3 e' + e = 0
    let plant = plant();
    let controller = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
    let segment =
        HarmonicSegment::new(0.0, 0.0, 1.0, [0.0; 3], [0.0; 3], [0.0; 3], [0.2, 0.0, 0.0]).unwrap();
    let reference = PathReference::new(plant.description(), vec![segment], 0.0).unwrap();
    let options = SimOptions::new(0.01, 10.0).unwrap();
    let result = simulate(&plant, &controller, &reference, &[0.1, 0.2], options).unwrap();
    assert_eq!(result.status, Status::Ok, "{}", result.message);
    let (s3, t) = (3f64.sqrt(), 10.0f64);
    // e = e^{-√3 t/2} (A cos(t/2) + B sin(t/2)), e(0) = 0.1, e'(0) = 0
    let (a, b) = (0.1, 0.1 * s3);
    let expected = (-s3 * t / 2.0).exp() * (a * (t / 2.0).cos() + b * (t / 2.0).sin());
    let last = *result.error.last().unwrap();
    assert!((last - expected).abs() < 1e-8, "{last} vs {expected}");
}

/// The exact controller of the simulated program shares its tapes' work with the plant's
/// right-hand side at every stage and with the record at every adaptive sample (SPEC §8.4);
/// a controller of an equal program written otherwise (a sum's operands swapped, which IEEE
/// rounds alike) shares nothing. Both give the same run, bit for bit, under RK4 and RK45.
#[test]
fn sharing_the_exact_controller_s_work_changes_nothing() {
    let mut source = pendulum();
    // torque = μ / cos θ: a value of the record's that does not depend on μ
    source["tapes"]["physical_inputs"] =
        json!({"ops": [["x", 0], ["cos", 0], ["u", 0], ["div", 2, 1]], "outputs": [3]});
    let plant = AnyPlant::new(ProgramPlant::from_json(&source.to_string()).unwrap());
    let mut swapped = source.clone();
    swapped["tapes"]["rhs"]["ops"][7] = json!(["add", 6, 5]);
    let other = AnyPlant::new(ProgramPlant::from_json(&swapped.to_string()).unwrap());
    let segment =
        HarmonicSegment::new(0.0, 0.0, 1.0, [0.0; 3], [0.0; 3], [0.0; 3], [0.2, 0.0, 0.0]).unwrap();
    let reference = PathReference::new(plant.description(), vec![segment], 0.0).unwrap();
    let rk45 = Integrator::Rk45 {
        rtol: 1e-9,
        atol: 1e-9,
    };
    for integrator in [Integrator::Rk4, rk45] {
        let options = SimOptions::new(0.01, 5.0)
            .unwrap()
            .with_integrator(integrator)
            .unwrap();
        let runs: Vec<_> = [&plant, &other]
            .iter()
            .map(|believed| {
                let controller =
                    AnyController::new(believed, ControllerVariant::Exact, None, None).unwrap();
                simulate(
                    &plant,
                    &controller,
                    &reference,
                    &[0.1, 0.2],
                    options.clone(),
                )
                .unwrap()
            })
            .collect();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let columns = |r: &pml_core::SimResult| {
            [&r.state, &r.mu, &r.inputs, &r.eta, &r.error].map(|c| bits(c))
        };
        assert_eq!(runs[0].status, Status::Ok, "{}", runs[0].message);
        assert!(runs[0].inputs.iter().all(|v| v.is_finite() && *v != 0.0));
        assert_eq!(columns(&runs[0]), columns(&runs[1]), "{integrator:?}");
    }
}

#[test]
fn malformed_programs_are_errors_naming_the_part() {
    let cases: [(&str, Value, &str); 9] = [
        (
            "/format",
            json!("other"),
            "program: 'format' must be \"pmlrs-program\"",
        ),
        (
            "/version",
            json!(1),
            "program: version 1 is not supported (this pmlrs reads version 2)",
        ),
        (
            "/actuation",
            json!([["chain", [2]]]),
            "program: actuation[0]: state 2 is repeated or not a state",
        ),
        (
            "/relative_degrees",
            json!([1]),
            "program: relative degrees [1] must sum to the 2 states (full-state linearization)",
        ),
        (
            "/parameters",
            json!([f64::NAN]),
            "program: parameters[0] must be a finite number, got null",
        ),
        (
            "/coordinates/0/state",
            json!(5),
            "program: coordinates[0].state 5 is not a state",
        ),
        (
            "/coordinates/0/vertices",
            json!([1.0, 0.0]),
            "grids['theta']: ",
        ),
        (
            "/atoms/0/channels",
            json!([[0]]),
            "program: atoms[0].channels must start with the value []",
        ),
        (
            "/tapes/lie/ops/2",
            json!(["c", 1]),
            "program: tapes.lie.ops[2]: channel index 1 is not below 1",
        ),
    ];
    for (pointer, replacement, message) in cases {
        let mut program = pendulum();
        *program.pointer_mut(pointer).unwrap() = replacement;
        let err = ProgramPlant::from_json(&program.to_string()).unwrap_err();
        assert!(err.to_string().starts_with(message), "{pointer}: {err}");
    }
    assert!(ProgramPlant::from_json("{")
        .unwrap_err()
        .to_string()
        .starts_with("program: not valid JSON"));
}

/// A parameter listed in `positive_parameters` must be positive in the program and in
/// every plant made from it with other values (a controller's belief, SPEC §6.2).
#[test]
fn positive_parameters_refuse_values_that_are_not_positive() {
    let mut program = pendulum();
    program["positive_parameters"] = json!([0]);
    let plant = ProgramPlant::from_json(&program.to_string()).unwrap();
    assert!(plant.with_parameters(&[2.0]).is_ok());
    for value in [0.0, -1.0] {
        let err = plant.with_parameters(&[value]).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("g_over_l must be finite and positive, got {value:?}")
        );
    }
    assert!(ProgramPlant::from_json(&pendulum().to_string())
        .unwrap()
        .with_parameters(&[0.0])
        .is_ok());
    for (positive, parameters, message) in [
        (
            json!([1]),
            json!([9.81]),
            "program: positive_parameters: 1 is repeated or not a parameter",
        ),
        (
            json!([0, 0]),
            json!([9.81]),
            "program: positive_parameters: 0 is repeated or not a parameter",
        ),
        (
            json!([0]),
            json!([0.0]),
            "program: parameters[0] (g_over_l) must be positive, got 0.0",
        ),
    ] {
        let mut program = pendulum();
        program["positive_parameters"] = positive;
        program["parameters"] = parameters;
        let err = ProgramPlant::from_json(&program.to_string()).unwrap_err();
        assert_eq!(err.to_string(), message);
    }
}

/// Every leaf of `value` with its JSON pointer.
fn leaves(value: &Value, path: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => map
            .iter()
            .for_each(|(k, v)| leaves(v, format!("{path}/{k}"), out)),
        Value::Array(items) => items
            .iter()
            .enumerate()
            .for_each(|(i, v)| leaves(v, format!("{path}/{i}"), out)),
        _ => out.push(path),
    }
}

fn any_leaf() -> impl proptest::strategy::Strategy<Value = Value> {
    use proptest::prelude::*;
    prop_oneof![
        Just(json!(null)),
        Just(json!(-1)),
        Just(json!(0)),
        Just(json!(1)),
        Just(json!(7)),
        Just(json!(4294967296u64)),
        Just(json!(1e308)),
        Just(json!(-0.5)),
        Just(json!("x")),
        Just(json!("mul")),
        Just(json!([])),
        Just(json!({})),
    ]
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 512, ..Default::default() })]

    /// A program with any of its leaves replaced is refused with a message or
    /// accepted and then evaluates without panicking (hostile input, SPEC §8.4).
    #[test]
    fn mutated_programs_never_panic(picks in proptest::collection::vec((0usize..1000, any_leaf()), 1..4)) {
        let mut program = pendulum();
        let mut paths = Vec::new();
        leaves(&program, String::new(), &mut paths);
        for (i, leaf) in picks {
            *program.pointer_mut(&paths[i % paths.len()]).unwrap() = leaf;
        }
        match ProgramPlant::from_json(&program.to_string()) {
            Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
            Ok(plant) => {
                let plant = AnyPlant::new(plant);
                let n = plant.n_states();
                let mut dx = vec![0.0; n];
                let _ = plant.rhs(&vec![0.3; n], &vec![0.1; plant.n_inputs()], &mut dx);
                for variant in ControllerVariant::ALL {
                    if let Ok(c) = AnyController::new(&plant, variant, None, None) {
                        let _ = c.lie_terms(&vec![0.2; n]);
                    }
                }
            }
        }
    }
}
