//! The exchange protocol between real processes: a scripted participant (written against the
//! SDK) and a test-side coupler on `CouplerLink`. Each test runs under a watchdog with its own
//! run prefix, and its guard asserts that nothing of the run is left in shared memory.

use fsi_tests::echo::{test_force, EchoModel, ScriptSetup};
use fsi_tests::harness::{TestRun, ANSWER};
use protocol::geometry::Aabb;
use protocol::participant::{ParticipantError, StateReport, StepInput};
use protocol::transport::LinkError;
use protocol::{Role, PROTOCOL_VERSION};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_scripted_participant");

fn start(name: &str, role: Role, args: &[&str]) -> TestRun {
    TestRun::start(name, EXE.as_ref(), role, args)
}

/// The step input of `step`: sparse forces with ids for the fluid role, one per point for the
/// structure role.
fn input(role: Role, step: u64, points: usize) -> StepInput {
    let dt = 0.25;
    match role {
        Role::Fluid => {
            let ids: Vec<u32> = (0..points as u32)
                .filter(|i| (i + step as u32).is_multiple_of(3))
                .collect();
            StepInput {
                step,
                time: step as f64 * dt,
                dt,
                forces: ids.iter().map(|&i| test_force(i as usize, step)).collect(),
                force_ids: ids,
                mesh_positions: vec![[1.0, 2.0, 3.0]; 4],
                ..Default::default()
            }
        }
        Role::Structure => StepInput {
            step,
            time: step as f64 * dt,
            dt,
            forces: (0..points).map(|i| test_force(i, step)).collect(),
            ..Default::default()
        },
    }
}

fn expected_report(model: &EchoModel, report_box: Option<&Aabb>) -> StateReport {
    let mut r = StateReport::default();
    model.report(report_box, &mut r);
    r
}

/// Compares everything but the timing field.
fn assert_same_state(got: &StateReport, want: &StateReport) {
    let mut got = got.clone();
    got.compute_seconds = 0.0;
    assert_eq!(&got, want);
}

#[test]
fn handshake_steps_requests_and_shutdown_deliver_every_bit() {
    for role in [Role::Structure, Role::Fluid] {
        let points = 50;
        let mut run = start("handshake", role, &["--role", role.as_str()]);
        let hello = run.hello().unwrap();
        assert_eq!(hello.role, role);
        assert_eq!(hello.protocol_version, PROTOCOL_VERSION);
        assert_eq!(hello.pid, run.peer.pid);
        assert!(hello.capabilities.contains(&"checkpoint".to_string()));
        let setup = ScriptSetup {
            points: points as u64,
            dt: 0.25,
        };
        let b = Aabb {
            min: [-1e9; 3],
            max: [1e9, 1e9, 0.3],
        };
        let report_box = (role == Role::Fluid).then_some(b);
        let reply = run.setup(&setup, report_box).unwrap();
        assert_eq!(reply.points, points as u64);

        let mut model = EchoModel::new(role, &setup);
        let first = run.state(0, ANSWER).unwrap();
        assert_same_state(&first, &expected_report(&model, report_box.as_ref()));
        if role == Role::Fluid {
            assert!(
                !first.ids.is_empty() && first.ids.len() < points,
                "the box limits the report"
            );
        }
        for step in 0..12 {
            let mut inp = input(role, step, points);
            inp.report_box = report_box;
            let got = run.step(&inp, ANSWER).unwrap();
            model.advance(&inp).unwrap();
            assert_same_state(&got, &expected_report(&model, report_box.as_ref()));
            assert!(got.compute_seconds >= 0.0);
        }
        let frame = run
            .link
            .output_frame(ANSWER, &mut || run.peer.alive())
            .unwrap();
        assert_eq!(frame, model.frame());
        let cp = run
            .link
            .checkpoint(ANSWER, &mut || run.peer.alive())
            .unwrap();
        assert_eq!(cp, Some(model.checkpoint()));
        run.shutdown().unwrap();
        let status = run
            .peer
            .wait_exit(Duration::from_secs(10))
            .expect("participant exits");
        assert!(status.success(), "{status}: {}", run.peer.stderr());
    }
}

#[test]
fn a_restored_participant_continues_bit_identically() {
    let setup = ScriptSetup {
        points: 40,
        dt: 0.25,
    };
    let role = Role::Structure;
    // Uninterrupted: 8 steps, checkpoint after 4.
    let mut a = start("restore-a", role, &[]);
    a.hello().unwrap();
    a.setup(&setup, None).unwrap();
    a.state(0, ANSWER).unwrap();
    let mut checkpoint = None;
    let mut last = StateReport::default();
    for step in 0..8 {
        last = a.step(&input(role, step, 40), ANSWER).unwrap();
        if step == 3 {
            checkpoint = a.link.checkpoint(ANSWER, &mut || a.peer.alive()).unwrap();
        }
    }
    a.shutdown().unwrap();
    // Resumed: a new process, setup, restore at step 4, 4 more steps.
    let mut b = start("restore-b", role, &[]);
    b.hello().unwrap();
    b.setup(&setup, None).unwrap();
    b.link
        .restore(
            checkpoint.expect("checkpoint supported"),
            ANSWER,
            &mut || b.peer.alive(),
        )
        .unwrap();
    b.state(4, ANSWER).unwrap();
    let mut resumed = StateReport::default();
    for step in 4..8 {
        resumed = b.step(&input(role, step, 40), ANSWER).unwrap();
    }
    b.shutdown().unwrap();
    resumed.compute_seconds = 0.0;
    last.compute_seconds = 0.0;
    assert_eq!(resumed, last);
}

#[test]
fn another_protocol_version_is_refused_with_both_versions_named() {
    let mut run = start("version", Role::Structure, &["--mode", "wrong-version"]);
    let err = run.hello().unwrap_err();
    match &err {
        LinkError::Version { theirs, ours, .. } => {
            assert_eq!(*theirs, PROTOCOL_VERSION + 998);
            assert_eq!(*ours, PROTOCOL_VERSION);
        }
        other => panic!("expected a version error, got {other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("version {}", PROTOCOL_VERSION + 998)),
        "{msg}"
    );
    assert!(msg.contains("structure"), "{msg}");
    let status = run
        .peer
        .wait_exit(Duration::from_secs(10))
        .expect("refused participant exits");
    assert_eq!(status.code(), Some(3));
    let stderr = run.peer.stderr();
    assert!(
        stderr.contains("refused") && stderr.contains("version"),
        "{stderr}"
    );
}

#[test]
fn a_wrong_step_index_is_an_error_naming_role_and_step() {
    let mut run = start(
        "wrong-step",
        Role::Fluid,
        &["--role", "fluid", "--wrong-step-at", "5"],
    );
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 30,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    for step in 0..4 {
        run.step(&input(Role::Fluid, step, 30), ANSWER).unwrap();
    }
    let err = run.step(&input(Role::Fluid, 4, 30), ANSWER).unwrap_err();
    assert!(
        matches!(
            err,
            LinkError::Protocol {
                role: Role::Fluid,
                step: Some(5),
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("fluid") && msg.contains("step 5") && msg.contains("step 6"),
        "{msg}"
    );
}

#[test]
fn inconsistent_array_lengths_are_an_error_naming_role_and_step() {
    let mut run = start("short", Role::Structure, &["--short-at", "3"]);
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 30,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    for step in 0..2 {
        run.step(&input(Role::Structure, step, 30), ANSWER).unwrap();
    }
    let err = run
        .step(&input(Role::Structure, 2, 30), ANSWER)
        .unwrap_err();
    assert!(
        matches!(
            err,
            LinkError::Participant {
                role: Role::Structure,
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(msg.contains("structure") && msg.contains("step 3"), "{msg}");
    assert!(msg.contains("30 positions but 29 velocities"), "{msg}");
    let status = run.peer.wait_exit(Duration::from_secs(10)).expect("exits");
    assert!(!status.success());
}

#[test]
fn a_participant_error_reaches_the_coupler_in_its_own_words() {
    let mut run = start(
        "unstable",
        Role::Fluid,
        &["--role", "fluid", "--unstable-at", "2"],
    );
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 10,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    run.step(&input(Role::Fluid, 0, 10), ANSWER).unwrap();
    let err = run.step(&input(Role::Fluid, 1, 10), ANSWER).unwrap_err();
    match err {
        LinkError::Participant {
            role: Role::Fluid,
            error:
                ParticipantError::Unstable {
                    step: 2,
                    ref message,
                },
        } => assert!(message.contains("ρ ≤ 0"), "{message}"),
        other => panic!("{other:?}"),
    }

    let mut run = start("fail-setup", Role::Structure, &["--fail-setup"]);
    run.hello().unwrap();
    let err = run
        .setup(
            &ScriptSetup {
                points: 10,
                dt: 0.25,
            },
            None,
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            LinkError::Participant {
                error: ParticipantError::Setup(_),
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("out of range"), "{err}");
}

#[test]
fn a_setup_that_does_not_decode_is_reported_by_the_participant() {
    let mut run = start("bad-setup", Role::Structure, &[]);
    run.hello().unwrap();
    let err = run
        .link
        .setup(vec![0xff; 3], None, ANSWER, &mut || run.peer.alive())
        .unwrap_err();
    match &err {
        LinkError::Participant {
            error: ParticipantError::Setup(m),
            ..
        } => assert!(m.contains("cannot decode the setup"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_flood_of_unexpected_messages_is_a_protocol_error() {
    let mut run = start("flood", Role::Structure, &["--mode", "flood"]);
    run.hello().unwrap();
    let err = run
        .setup(
            &ScriptSetup {
                points: 10,
                dt: 0.25,
            },
            None,
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            LinkError::Protocol {
                role: Role::Structure,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("expected SetupDone, got Restored"),
        "{err}"
    );
}

/// A pseudo-random step in [lo, hi) (from the clock: which step does not matter, only that the
/// test does not always hit the same one).
fn some_step(lo: u64, hi: u64) -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    lo + nanos % (hi - lo)
}

#[test]
fn a_participant_killed_at_a_random_step_is_detected_at_once() {
    let kill_at = some_step(1, 20);
    let mut run = start("kill-9", Role::Fluid, &["--role", "fluid"]);
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 100,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    for step in 0..kill_at {
        run.step(&input(Role::Fluid, step, 100), ANSWER).unwrap();
    }
    run.peer.signal(libc::SIGKILL);
    let t0 = Instant::now();
    // The state timeout is long; only the liveness check can end the wait early.
    let err = run
        .step(&input(Role::Fluid, kill_at, 100), Duration::from_secs(30))
        .unwrap_err();
    // PeerDied below (not a timeout) says the liveness check ended the wait.
    eprintln!("death noticed after {:?}", t0.elapsed());
    assert!(
        matches!(err, LinkError::PeerDied { role: Role::Fluid, step: Some(s), .. } if s == kill_at + 1),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("fluid participant died") && msg.contains("signal: 9"),
        "{msg}"
    );
}

#[test]
fn a_participant_that_crashes_is_detected_and_reported() {
    let mut run = start("abort", Role::Structure, &["--crash-at", "3"]);
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 10,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    run.step(&input(Role::Structure, 0, 10), ANSWER).unwrap();
    run.step(&input(Role::Structure, 1, 10), ANSWER).unwrap();
    let err = run
        .step(&input(Role::Structure, 2, 10), Duration::from_secs(30))
        .unwrap_err();
    assert!(
        matches!(err, LinkError::PeerDied { step: Some(3), .. }),
        "{err:?}"
    );
}

#[test]
fn a_participant_that_stops_answering_hits_the_deadline() {
    let mut run = start("sigstop", Role::Structure, &[]);
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 10,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    run.step(&input(Role::Structure, 0, 10), ANSWER).unwrap();
    run.peer.signal(libc::SIGSTOP);
    let err = run
        .step(&input(Role::Structure, 1, 10), Duration::from_millis(600))
        .unwrap_err();
    assert!(
        matches!(
            err,
            LinkError::Timeout {
                role: Role::Structure,
                step: Some(2),
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("structure participant stopped answering at step 2")
            && msg.contains("no state"),
        "{msg}"
    );
    run.peer.signal(libc::SIGCONT);

    // A participant hung inside its solver: the same.
    let mut run = start("hang", Role::Structure, &["--hang-at", "1"]);
    run.hello().unwrap();
    run.setup(
        &ScriptSetup {
            points: 10,
            dt: 0.25,
        },
        None,
    )
    .unwrap();
    run.state(0, ANSWER).unwrap();
    let err = run
        .step(&input(Role::Structure, 0, 10), Duration::from_millis(400))
        .unwrap_err();
    assert!(
        matches!(err, LinkError::Timeout { step: Some(1), .. }),
        "{err:?}"
    );
}

#[test]
fn two_runs_at_once_are_isolated_and_both_complete() {
    let runs: Vec<_> = (0..2)
        .map(|k| {
            std::thread::spawn(move || {
                let role = if k == 0 { Role::Fluid } else { Role::Structure };
                let points = 20 + 10 * k;
                let setup = ScriptSetup {
                    points: points as u64,
                    dt: 0.25,
                };
                let mut run = start("parallel", role, &["--role", role.as_str()]);
                run.hello().unwrap();
                run.setup(&setup, None).unwrap();
                let mut model = EchoModel::new(role, &setup);
                run.state(0, ANSWER).unwrap();
                for step in 0..40 {
                    let inp = input(role, step, points);
                    let got = run.step(&inp, ANSWER).unwrap();
                    model.advance(&inp).unwrap();
                    assert_same_state(&got, &expected_report(&model, None));
                }
                run.shutdown().unwrap();
                assert!(run
                    .peer
                    .wait_exit(Duration::from_secs(10))
                    .unwrap()
                    .success());
                run.prefix().to_string()
            })
        })
        .collect();
    let prefixes: Vec<String> = runs.into_iter().map(|h| h.join().unwrap()).collect();
    assert_ne!(prefixes[0], prefixes[1]);
}

#[test]
fn a_million_points_arrive_intact_both_ways() {
    let n = 1_000_000;
    let role = Role::Fluid;
    let setup = ScriptSetup {
        points: n as u64,
        dt: 0.5,
    };
    let mut run = start("million", role, &["--role", "fluid"]);
    run.hello().unwrap();
    run.setup(&setup, None).unwrap();
    let mut model = EchoModel::new(role, &setup);
    let first = run.state(0, ANSWER).unwrap();
    assert_eq!(first.positions.len(), n);
    assert_same_state(&first, &expected_report(&model, None));
    for step in 0..2 {
        // Every point gets a force, ids in reverse order.
        let ids: Vec<u32> = (0..n as u32).rev().collect();
        let inp = StepInput {
            step,
            dt: 0.5,
            forces: ids.iter().map(|&i| test_force(i as usize, step)).collect(),
            force_ids: ids,
            ..Default::default()
        };
        let got = run.step(&inp, ANSWER).unwrap();
        model.advance(&inp).unwrap();
        let want = expected_report(&model, None);
        // Bit-exact: compare bit patterns, not float equality.
        let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.positions), bits(&want.positions));
        assert_eq!(bits(&got.velocities), bits(&want.velocities));
        assert_eq!(got.ids, want.ids);
    }
    // An output frame of a million points (~50 MB of codec bytes) on the control channel.
    let frame = run
        .link
        .output_frame(ANSWER, &mut || run.peer.alive())
        .unwrap();
    assert_eq!(frame, model.frame());
    run.shutdown().unwrap();
}

#[test]
fn a_participant_gives_up_when_the_coupler_stays_silent() {
    let mut run = start("idle", Role::Structure, &["--idle-timeout-seconds", "0.5"]);
    run.hello().unwrap();
    // No setup follows.
    let status = run
        .peer
        .wait_exit(Duration::from_secs(10))
        .expect("exits on its own");
    assert!(!status.success());
    let stderr = run.peer.stderr();
    assert!(stderr.contains("coupler stopped answering"), "{stderr}");
}

#[test]
fn closing_the_link_ends_the_participant() {
    let run = start("close", Role::Structure, &[]);
    let TestRun {
        mut link,
        mut peer,
        shm,
        ..
    } = run;
    link.wait_hello(ANSWER, &mut || peer.alive()).unwrap();
    drop(link); // the coupler goes away without Shutdown (its process stays)
    let t0 = Instant::now();
    let status = peer
        .wait_exit(Duration::from_secs(10))
        .expect("participant exits");
    eprintln!(
        "participant exited {:?} after the link closed",
        t0.elapsed()
    );
    assert!(!status.success());
    let stderr = peer.stderr();
    assert!(
        stderr.contains("coupler") && stderr.contains("closed"),
        "{stderr}"
    );
    drop(peer);
    drop(shm);
}
