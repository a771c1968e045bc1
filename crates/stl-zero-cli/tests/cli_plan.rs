//! `stl-zero plan`, run as a user would.

use std::process::Command;

/// `stl-zero plan` on the shipped 9x9 map.
fn plan(args: &[&str]) -> std::process::Output {
    plan_on("maze9.txt", args)
}

/// The JSON a successful run printed; a failed one fails the test with `what` and its stderr.
fn json_of(out: &std::process::Output, what: &str) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The JSON of a run on `map` (of `examples/data`, 12 m cells) judged from outside the planner
/// (`stl-verify`): its nominal and executed trajectories meet its formula, collision-free.
fn met_from_outside(v: &serde_json::Value, map: &str) {
    let path = format!("{}/../../examples/data/{map}", env!("CARGO_MANIFEST_DIR"));
    let maze = stl_maze::Maze::from_text(&std::fs::read_to_string(path).unwrap(), 12.0).unwrap();
    let formula = stl_core::parse(v["formula"].as_str().unwrap()).unwrap();
    let points = |key: &str| -> Vec<[f64; 2]> { serde_json::from_value(v[key].clone()).unwrap() };
    let maps = stl_verify::Maps::fixed(&maze);
    for key in ["nominal", "executed"] {
        let verdict = stl_verify::judge(&formula, &maps, &points(key)).unwrap();
        assert!(verdict.met(), "{key}: {verdict:?}");
    }
}

/// A `--config` file holding `settings`, and the two arguments that pass it.
fn config(settings: serde_json::Value) -> [String; 2] {
    static FILES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = FILES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("stl-zero-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{n}.json"));
    std::fs::write(&path, settings.to_string()).unwrap();
    ["--config".to_string(), path.to_str().unwrap().to_string()]
}

/// The arguments of a `--config` file whose `generator.rollout.whole` is `whole`.
#[cfg(feature = "learned")]
fn whole(whole: serde_json::Value) -> [String; 2] {
    config(serde_json::json!({"generator": {"rollout": {"whole": whole}}}))
}

/// `args` as the `&str`s `plan` takes.
fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// `stl-zero plan` on `map` of `examples/data`.
fn plan_on(map: &str, args: &[&str]) -> std::process::Output {
    let path = format!("{}/../../examples/data/{map}", env!("CARGO_MANIFEST_DIR"));
    Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["plan", "--map", &path])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn json_has_the_fields_scripts_use_and_pictures_are_written() {
    let dir = std::env::temp_dir().join(format!("stl-zero-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (svg, png) = (dir.join("p.svg"), dir.join("p.png"));
    let args = |picture: &std::path::Path| {
        plan(&[
            "--start",
            "66,54",
            "--formula",
            "F[0,80] (in(A) | in(B)) & G[0,80] !in(D)",
            "--dynamics",
            "uni",
            "--pipeline",
            "plain",
            "--json",
            "--picture",
            picture.to_str().unwrap(),
        ])
    };
    let out = args(&svg);
    assert_eq!(
        json_of(&args(&png), "png")["nominal"],
        json_of(&out, "svg")["nominal"]
    );
    let v = json_of(&out, "");
    assert_eq!(v["branch"], "F[0,80] in(B) & G[0,80] out(D)");
    met_from_outside(&v, "maze9.txt");
    assert!(v["executed_robustness"].as_f64().unwrap() > 0.0);
    assert_eq!(v["collision_free"], true);
    assert_eq!(v["success"], true);
    assert_eq!(v["dynamics"], "uni");
    // Every stage's time is a number, and the total covers them.
    let t = &v["timings"];
    let stage = |k: &str| t[k].as_f64().unwrap();
    let stages = [
        "parse_us",
        "dnf_us",
        "selection_us",
        "schedule_us",
        "generate_us",
        "check_us",
    ];
    assert!(
        stages.iter().map(|k| stage(k)).sum::<f64>() <= stage("total_us") + 1.0,
        "{t}"
    );
    // The ranking names its branches as text, best first, with their score terms.
    assert_eq!(v["ranking"]["order"][0]["branch"], v["branch"]);
    assert_eq!(v["ranking"]["order"].as_array().unwrap().len(), 2);
    assert!(
        v["ranking"]["order"][1]["score"]["score"].as_f64().unwrap()
            >= v["score"]["score"].as_f64().unwrap()
    );
    assert_eq!(v["attempts"][0]["outcome"]["kind"], "accepted");
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        svg_text.starts_with("<svg") && svg_text.contains("F[0,80] in(B) &amp; G[0,80] out(D)")
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn bad_input_fails_with_a_message() {
    let out = plan(&["--start", "6,6", "--formula", "F[0,80] in(A)"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("obstacle"));
    let out = plan(&["--start", "66;54", "--formula", "F[0,80] in(A)"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a position"));
    let out = plan(&["--start", "66,54", "--formula", "F[0,80] in(Q)"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown region `Q`"));
    // A leg-wise second try only stands behind the Transformer alone.
    let file = config(serde_json::json!({"legwise_fallback": 8}));
    let args = [
        &["--start", "66,54", "--formula", "F[0,80] in(A)"][..],
        &["--pipeline", "plain"],
    ];
    let out = plan(&[&args.concat()[..], &strs(&file)].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("the plain pipeline has no `legwise_fallback`"),
        "{err}"
    );
    // A file that is not JSON, or names a setting there is none of, says which file.
    let missing = std::env::temp_dir().join("stl-zero-no-such-config.json");
    let out = plan(&[&args.concat()[..], &["--config", missing.to_str().unwrap()]].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("stl-zero-no-such-config.json"),
        "{err}"
    );
    let file = config(serde_json::json!({"planner": {"budget": 2}}));
    let out = plan(&[&args.concat()[..], &strs(&file)].concat());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&file[1]) && err.contains("unknown field `budget`"),
        "{err}"
    );
}

#[test]
fn the_default_pipeline_is_the_learned_one_and_says_which_generator_planned() {
    let out = plan(&[
        "--start",
        "66,54",
        "--formula",
        "F[0,80] (in(A) | in(B))",
        "--json",
    ]);
    let v = json_of(&out, "");
    let c = &v["parts"];
    assert_eq!(c["selector"], "heuristic");
    if cfg!(feature = "learned") {
        assert_eq!(c["pipeline"], "learned");
        // Learned times, unless they left no schedule and the BFS fallback scheduled.
        let fallback = c["travel_fallback"].as_bool().unwrap();
        assert_eq!(c["travel"], if fallback { "bfs" } else { "learned" });
        let fallback = c["generator_fallback"].as_bool().unwrap();
        assert_eq!(
            c["generator"],
            if fallback { "geometric" } else { "transformer" }
        );
    } else {
        assert_eq!(c["pipeline"], "plain");
        assert_eq!(c["generator"], "geometric");
    }
    met_from_outside(&v, "maze9.txt");
    // Bad values, each with the error that names it.
    let out = plan(&[
        "--start",
        "66,54",
        "--formula",
        "F[0,80] in(A)",
        "--pipeline=fancy",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("invalid value 'fancy' for '--pipeline"),
        "{err}"
    );
    let generator = |says: &'static str| {
        if cfg!(feature = "learned") {
            says
        } else {
            "the plain pipeline has no `generator`"
        }
    };
    for (settings, says) in [
        (
            serde_json::json!({"planner": {"fallback_times": "bfs"}}),
            "unknown variant `bfs`, expected `shared` or `own`",
        ),
        (
            serde_json::json!({"planner": {"speed_bound": 0}}),
            "planner.speed_bound: `0` is not a positive speed",
        ),
        (
            serde_json::json!({"generator": {"rollout": {"whole": {"noise": -1}}}}),
            generator("generator.rollout.whole.noise: `-1` is not a number >= 0"),
        ),
        (
            serde_json::json!({"generator": {"rollout": {"whole": {"overrun": -0.5}}}}),
            generator("generator.rollout.whole.overrun: `-0.5` is not a number >= 0"),
        ),
        (
            serde_json::json!({"generator": {"resample_growth": 0}}),
            generator("generator.resample_growth: `0` must be at least 1"),
        ),
        (
            serde_json::json!({"generator": {"candidates": 0}}),
            generator("generator.candidates: `0` must be at least 1"),
        ),
        (
            serde_json::json!({"generator": {"tokens_per_step": 0}}),
            generator("generator.tokens_per_step: `0` is not a number > 0"),
        ),
        (
            serde_json::json!({"generator": {"post": {"wall_clearance": -2}}}),
            generator("generator.post.wall_clearance: `-2` is not a number >= 0"),
        ),
        (
            // Leg-wise legs end at their scheduled steps: there is no overrun to set.
            serde_json::json!({"generator": {"rollout": {"legwise": {"overrun": 1}}}}),
            generator("unknown field `overrun`, expected `noise` or `retries`"),
        ),
        (
            serde_json::json!({"generator": {"rollout": {"whole": {"chaining": "sometimes"}}}}),
            generator("unknown variant `sometimes`, expected one of `never`, `long`, `always`"),
        ),
    ] {
        let file = config(settings.clone());
        let out = plan(
            &[
                &["--start", "66,54", "--formula", "F[0,80] in(A)"][..],
                &strs(&file),
            ]
            .concat(),
        );
        assert!(!out.status.success(), "{settings}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{settings}: {err}");
    }
}

#[cfg(feature = "learned")]
#[test]
fn a_plan_by_the_fallback_says_why_the_transformer_was_passed_over() {
    // No trajectory in a 9x9 maze of 12 m cells keeps 100 m of robustness and clearance.
    let args = ["--start", "66,54", "--formula", "F[0,80] (in(A) | in(B))"];
    let margins = config(serde_json::json!({
        "planner": {"primary_margin": 100, "primary_time_margin": 2}
    }));
    let args = [&args[..], &strs(&margins)].concat();
    let out = plan(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("passed over: transformer: "), "{text}");
    assert!(text.contains("from the geometric generator"), "{text}");
    let out = plan(&[&args[..], &["--json"]].concat());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let outcome = &v["attempts"][0]["outcome"];
    assert_eq!(outcome["kind"], "accepted");
    assert_eq!(outcome["generator"], "geometric");
    assert_eq!(outcome["passed_over"][0]["generator"], "transformer");
}

#[cfg(feature = "learned")]
#[test]
fn the_transformer_alone_plans_whole_chained_and_unshielded() {
    // Two visits: chained generation restarts the model after the first, so its trajectory
    // differs from the whole rollout's; each is the Transformer's, checked and met.
    let formula = "F[0,60] in(A) & F[60,160] in(B)";
    let run = |settings: serde_json::Value| {
        let file = config(settings.clone());
        let args = [
            &["--start", "66,54", "--formula", formula][..],
            &["--pipeline", "transformer-bfs", "--json"],
            &strs(&file),
        ]
        .concat();
        let out = plan(&args);
        let v = json_of(&out, &settings.to_string());
        assert_eq!(v["parts"]["generator"], "transformer", "{settings}");
        met_from_outside(&v, "maze9.txt");
        v["nominal"].clone()
    };
    let rollout =
        |whole: serde_json::Value| serde_json::json!({"generator": {"rollout": {"whole": whole}}});
    // The Transformer alone splits B's leg (about 100 steps) at waypoints and chains the
    // task; rolled out whole, with its legs left whole, it makes another plan.
    let whole = run(rollout(
        serde_json::json!({"chaining": "never", "waypoints": 0}),
    ));
    assert_ne!(whole, run(serde_json::json!({})));
    assert_ne!(
        whole,
        run(rollout(
            serde_json::json!({"chaining": "always", "waypoints": 0})
        ))
    );
    // Two legs, neither split: not a long task, so `long` rolls it out whole.
    assert_eq!(
        whole,
        run(rollout(
            serde_json::json!({"chaining": "long", "waypoints": 0})
        ))
    );
    // No step of this plan, cut at its last scheduled step and asked for the scheduled
    // arrivals, needed the shield: without it the plan is the same. (Some of the candidates
    // that go on past it for B do need it, and so does the eager plan, which sets off for B
    // sooner.)
    let cut =
        serde_json::json!({"chaining": "never", "waypoints": 0, "overrun": 0, "eager": false});
    let unshielded =
        serde_json::json!({"generator": {"shield": false, "rollout": {"whole": cut.clone()}}});
    assert_eq!(run(rollout(cut)), run(unshielded));
    // The whole trajectory passed: without the leg-wise second try the plan is the same.
    let alone = serde_json::json!({
        "legwise_fallback": 0,
        "generator": {"rollout": {"whole": {"chaining": "never", "waypoints": 0}}}
    });
    assert_eq!(whole, run(alone));
}

#[cfg(feature = "learned")]
#[test]
fn a_transformer_path_that_gets_to_c_late_is_re_timed_to_its_window() {
    // A by step 40, then C (the map's far corner) by step 86, rolled out whole (its legs left
    // whole, not chained). The model drives at the offline data's pace: cut at step 86 its
    // path is short of C, while a rollout that goes on until C is reached, re-timed, meets
    // the window (by step 80 it does not: setting off from rest at the nominal acceleration
    // and slowing through the turns, the re-timed path needs a few steps more).
    let run = |overrun: f64| {
        let file = config(serde_json::json!({
            "legwise_fallback": 0,
            "generator": {"rollout": {"whole": {"waypoints": 0, "overrun": overrun}}}
        }));
        let args = [
            &[
                "--start",
                "66,54",
                "--formula",
                "F[32,40] in(A) & F[70,86] in(C)",
            ][..],
            &["--pipeline", "transformer-bfs", "--json"],
            &strs(&file),
        ];
        plan(&args.concat())
    };
    let out = run(0.5);
    let v = json_of(&out, "");
    assert_eq!(v["parts"]["generator"], "transformer");
    met_from_outside(&v, "maze9.txt");
    // The nominal trajectory ends at the horizon, the overrun cut off.
    assert_eq!(v["nominal"].as_array().unwrap().len(), 87);
    let out = run(0.0);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("transformer: nominal robustness -"), "{err}");
}

#[cfg(feature = "learned")]
#[test]
fn the_default_chains_four_visits_and_each_piece_may_run_on_past_its_end() {
    // U5-0023 of the standard split: four visits on a 5x5 maze in 84 steps. Rolled out whole
    // (more legs than the model trained on), or chained with every piece cut at its
    // scheduled end, the Transformer's plan fails the check and the geometric fallback plans;
    // chained with each piece free to run on while its target is not entered (the default),
    // the Transformer's plan is taken and met.
    let map = "maze5-u5-0023.txt";
    let formula = "F[2,10] in(A) & F[17,31] in(B) & F[37,57] in(E) & F[56,84] (in(D) | in(C))";
    let run = |extra: &[String]| {
        let args = [
            &["--start", "18,18", "--formula", formula, "--json"][..],
            &strs(extra),
        ]
        .concat();
        let out = plan_on(map, &args);
        let v = json_of(&out, &format!("{extra:?}"));
        assert_eq!(v["success"], true, "{extra:?}");
        met_from_outside(&v, map);
        v
    };
    let never = whole(serde_json::json!({"chaining": "never"}));
    let on_time = whole(serde_json::json!({"chained_overrun": 0}));
    for extra in [never, on_time] {
        let v = run(&extra);
        assert_eq!(v["parts"]["generator"], "geometric", "{extra:?}");
        let over = &v["attempts"][0]["outcome"]["passed_over"][0];
        assert_eq!(over["generator"], "transformer", "{extra:?}");
        assert!(
            over["reason"]["robustness"].as_f64().unwrap() < 0.0,
            "{extra:?}"
        );
    }
    let v = run(&[]);
    assert_eq!(v["parts"]["generator"], "transformer");
    assert!(v["nominal_robustness"].as_f64().unwrap() > 1.5);
    // The re-timed plan ends at the horizon, what ran late taken out.
    assert_eq!(v["nominal"].as_array().unwrap().len(), 85);
}

#[cfg(feature = "learned")]
#[test]
fn a_long_leg_split_at_waypoints_and_chained_gets_the_transformer_there() {
    // On a 21x21 maze (a large-split map), E next to the start, then A 48 cells on in about
    // 300 steps: one leg longer than any the model trained on (160 steps). Four candidates,
    // no second round: the whole rollout, the waypoints alone and chaining alone each miss
    // A; split at waypoints and chained, the Transformer gets there.
    let run = |rollout: serde_json::Value| {
        let file = config(serde_json::json!({
            "legwise_fallback": 0,
            "planner": {"resample_rounds": 0},
            "generator": {"candidates": 4, "rollout": {"whole": rollout}}
        }));
        let args = [
            &[
                "--start",
                "150,210",
                "--formula",
                "F[18,32] in(E) & F[268,382] in(A)",
            ][..],
            &["--pipeline", "transformer-bfs", "--json"],
            &strs(&file),
        ]
        .concat();
        plan_on("maze21.txt", &args)
    };
    for extra in [
        serde_json::json!({"chaining": "never", "waypoints": 0}),
        serde_json::json!({"chaining": "never", "waypoints": 80}),
        serde_json::json!({"chaining": "always", "waypoints": 0}),
    ] {
        let out = run(extra.clone());
        assert!(!out.status.success(), "{extra:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("transformer: nominal robustness -"),
            "{extra:?}: {err}"
        );
    }
    // The pipeline's own settings (long tasks chained, legs of at most 30 steps, pieces
    // selected) make it too.
    for extra in [
        serde_json::json!({"chaining": "long", "waypoints": 80}),
        serde_json::json!({}),
    ] {
        let out = run(extra.clone());
        let v = json_of(&out, &format!("{extra:?}"));
        assert_eq!(v["parts"]["generator"], "transformer");
        assert_eq!(v["success"], true);
        met_from_outside(&v, "maze21.txt");
        assert_eq!(v["nominal"].as_array().unwrap().len(), 383);
    }
}

#[cfg(feature = "learned")]
#[test]
fn the_transformer_is_asked_for_a_visit_with_slack_at_the_eager_pace() {
    // The Quick start's task: B is scheduled for step 60, which the nominal cruise beats by
    // far. Asked for it at 1.25 times the BFS time (eager legs, the default) the Transformer's
    // path enters B's cell (row 1, col 7 of 12 m cells) well before the schedule's step, at
    // about the nominal cruise, and holds there; asked for the scheduled step (`eager: false`) it
    // gets there about then.
    let entered_b = |extra: &[String]| {
        let mut args = vec![
            "--start",
            "66,54",
            "--formula",
            "F[0,80] (in(A) | in(B)) & F[60,200] in(C) & G[0,200] !in(D)",
            "--json",
        ];
        args.extend(strs(extra));
        let out = plan(&args);
        let v = json_of(&out, "");
        assert_eq!(v["parts"]["generator"], "transformer");
        assert_eq!(v["schedule"]["visits"][0]["region"], "B");
        assert_eq!(v["schedule"]["visits"][0]["arrive_by"], 60);
        let in_b = |p: &serde_json::Value| {
            let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            (84.0..96.0).contains(&x) && (12.0..24.0).contains(&y)
        };
        let nominal = v["nominal"].as_array().unwrap().clone();
        let first = nominal.iter().position(in_b).expect("the path enters B");
        // How long it holds there from its entry on.
        let held = nominal[first..].iter().take_while(|p| in_b(p)).count();
        (first, held)
    };
    let (eager, held) = entered_b(&[]);
    let (scheduled, _) = entered_b(&whole(serde_json::json!({"eager": false})));
    assert!(
        eager + 10 < scheduled && scheduled <= 60,
        "{eager} / {scheduled}"
    );
    // 54 m to B's cell by the shortest way (up column 5, east along row 1): 27 steps at the
    // nominal 2 m per step, plus the start from rest and the turn (stretched to the 1.25
    // times the BFS time it was asked for, it entered at step 40).
    assert!(eager <= 35, "entered B at step {eager}");
    // Eager, it holds in B until near the scheduled step (it sets off for C from there).
    assert!(eager + held > 55, "entered at {eager}, held {held} steps");
}

#[test]
fn a_label_and_bounds_in_seconds_plan_on_a_labelled_map() {
    // chargers.txt labels C, D and E `charger`; from (90, 54) C is nearest. 60 s at the
    // robot's 0.5 s step is 120 steps.
    let out = plan_on(
        "chargers.txt",
        &[
            "--start",
            "90,54",
            "--formula",
            "eventually[0:60] in(@charger)",
            "--bounds",
            "seconds",
            "--pipeline",
            "plain",
            "--json",
        ],
    );
    let v = json_of(&out, "label");
    assert_eq!(v["formula"], "F[0,120] in(@charger)");
    assert_eq!(v["branch"], "F[0,120] in(C)");
    met_from_outside(&v, "chargers.txt");
    // A bound off the step grid is a usage error that says why.
    let out = plan_on(
        "chargers.txt",
        &[
            "--start",
            "90,54",
            "--formula",
            "F[0:0.2] in(@charger)",
            "--bounds",
            "seconds",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sampling period 0.5"), "{err}");
}

#[test]
fn a_pipelines_own_settings_file_plans_as_the_pipeline_does() {
    // `stl-zero config` prints the pipeline's whole settings; passed back with `--config`
    // they change nothing, and a file that changes one setting changes what it says.
    let printed = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["config"])
        .output()
        .unwrap();
    assert!(printed.status.success());
    let settings: serde_json::Value = serde_json::from_slice(&printed.stdout).unwrap();
    assert_eq!(settings["planner"]["branch_budget"], 3);
    assert_eq!(settings["selector"], "heuristic");
    let task = [
        "--start",
        "66,54",
        "--formula",
        "F[0,80] (in(A) | in(B))",
        "--json",
    ];
    let own = json_of(&plan(&task), "own");
    let file = config(settings);
    let again = json_of(&plan(&[&task[..], &strs(&file)].concat()), "file");
    assert_eq!(own["nominal"], again["nominal"]);
    assert_eq!(own["branch"], again["branch"]);
    // The selector by name, the rest as the pipeline has it.
    let random = config(serde_json::json!({"selector": "random", "selector_seed": 3}));
    let v = json_of(&plan(&[&task[..], &strs(&random)].concat()), "random");
    assert_eq!(v["parts"]["selector"], "random");
    assert_eq!(v["parts"]["pipeline"], own["parts"]["pipeline"]);
}
