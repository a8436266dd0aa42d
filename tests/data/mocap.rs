//! Data-suite tests for `danced::mocap`: the CMU salsa library (Daz/Poser names, declared 120 fps but
//! 60 fps) and CMU 131 (MotionBuilder names, 120 fps, CRLF).

use super::shared;
use danced::mocap::{self, fk, graph, AnalyzeOptions, BodyPart, SkeletonProfile};

fn salsa_files() -> Vec<std::path::PathBuf> {
    let dir = shared("motion/cmu-salsa");
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    v.sort();
    v
}

fn salsa_options() -> AnalyzeOptions {
    AnalyzeOptions {
        fps: Some(60.0),
        ..Default::default()
    }
}

#[test]
fn both_shared_rigs_parse_map_and_stand_about_one_body_height_tall() {
    for (rel, pelvis, hand, knee) in [
        ("motion/cmu-salsa/60_01_scaled.bvh", "hip", "lHand", "rShin"),
        (
            "motion/cmu-131/131_03.bvh",
            "Hips",
            "LeftWrist",
            "RightKnee",
        ),
    ] {
        let b = mocap::read_bvh(&shared(rel)).unwrap();
        let p = SkeletonProfile::detect(&b, &Default::default()).unwrap();
        let name = |part: BodyPart| b.joints[p.joints[part.index()]].name.as_str();
        assert_eq!(name(BodyPart::Pelvis), pelvis, "{rel}");
        // lHand (Daz) and lhand (CMU 131, at the wrist) both count for CMU; check the Daz one exactly.
        if rel.contains("salsa") {
            assert_eq!(name(BodyPart::LeftHand), hand);
        } else {
            assert!(
                ["lhand", "LeftWrist"].contains(&name(BodyPart::LeftHand)),
                "{}",
                name(BodyPart::LeftHand)
            );
        }
        assert_eq!(name(BodyPart::RightShin), knee, "{rel}");
        for i in [0, b.frames() / 2] {
            let pose = fk::pose_of_frame(&b, &p, b.frame(i));
            let head = pose.at(BodyPart::Head).y;
            let feet = pose
                .at(BodyPart::LeftFoot)
                .y
                .min(pose.at(BodyPart::RightFoot).y);
            // Standing: the head is 0.75–1 body heights above the lower ankle.
            assert!(
                (0.75..1.0).contains(&(head - feet)),
                "{rel} frame {i}: {}",
                head - feet
            );
        }
    }
}

#[test]
fn pruned_search_is_brute_force_on_a_real_take() {
    let files = salsa_files();
    let inputs = mocap::load_inputs(&files[..1]).unwrap();
    let (g, _) = mocap::analyze_inputs(inputs, &salsa_options()).unwrap();
    let frames = graph::LibraryFrames::new(&g.clips, 0.5);
    for eps in [0.02, 0.035, 0.06] {
        let fast = graph::similar_pairs(&frames, eps);
        assert!(!fast.is_empty());
        assert_eq!(fast, graph::similar_pairs_brute(&frames, eps), "eps {eps}");
    }
}

#[test]
fn the_salsa_library_makes_a_useful_graph() {
    let files = salsa_files();
    assert_eq!(files.len(), 8);
    let g = mocap::load_library(&[shared("motion/cmu-salsa")], &salsa_options()).unwrap();
    let frames: usize = g.clips.iter().map(|c| c.poses.len()).sum();
    assert_eq!(frames, 14_762);
    let n = g.figures.len();
    assert!((100..2000).contains(&n), "{n} figures");
    let mean = (0..n).map(|i| g.duration_s(i)).sum::<f64>() / n as f64;
    assert!((0.3..=3.0).contains(&mean), "mean figure {mean} s");
    let scc = g.largest_scc().len();
    assert!(scc * 2 > n, "largest SCC {scc} of {n}");
    assert!(g.transition_count() > n / 2);
    // Transitions between takes, not only within one.
    let across = (0..n)
        .flat_map(|i| g.next[i].iter().map(move |e| (i, e.to)))
        .filter(|&(a, b)| g.figures[a].clip != g.figures[b].clip);
    assert!(across.count() > 10);
    // Moves: about one to four a second on salsa at ~160 BPM.
    let moves: usize = g.figures.iter().map(|f| f.moves.len()).sum();
    let dur: f64 = g
        .clips
        .iter()
        .map(|c| (c.poses.len() - 1) as f64 * c.frame_time_s)
        .sum();
    assert!(
        (1.0..4.0).contains(&(moves as f64 / dur)),
        "{} moves/s",
        moves as f64 / dur
    );
    // The largest SCC alone has no dead ends.
    let sub = g.restricted_to(&g.largest_scc());
    assert!(sub.dead_ends().is_empty());
    // Every jump's alignment puts the next figure's first frame onto the last one within ε.
    let eps = salsa_options().epsilon;
    for (i, es) in g.next.iter().enumerate() {
        let last = &g.clips[g.figures[i].clip].poses[g.figures[i].end_frame];
        for e in es {
            let first = &g.clips[g.figures[e.to].clip].poses[g.figures[e.to].start_frame];
            let al = mocap::Alignment {
                distance: e.distance,
                rot_y: e.rot_y,
                offset_xz: e.offset_xz,
            };
            let rms = (last
                .pos
                .iter()
                .zip(&first.pos)
                .map(|(a, b)| (*a - al.apply(*b)).length_squared())
                .sum::<f32>()
                / BodyPart::COUNT as f32)
                .sqrt();
            assert!(rms < eps * 1.01, "edge {i}->{}: {rms}", e.to);
        }
    }
}

#[test]
fn cmu_131_analyses_at_its_own_frame_rate() {
    let g = mocap::load_library(
        &[shared("motion/cmu-131/131_03.bvh")],
        &AnalyzeOptions::default(),
    )
    .unwrap();
    assert_eq!(g.clips[0].poses.len(), 1102);
    assert!((g.clips[0].frame_time_s - 1.0 / 120.0).abs() < 1e-6);
    assert!(!g.figures.is_empty());
}

/// Salsa is danced with the feet: every take shows each foot lifting again and again (about one
/// lift every one to three beats at ~160 BPM), lifts of a few tenths of a second, the analysis
/// stores `step` phases with the figures, and steps take a good part of the dance.
#[test]
fn the_salsa_takes_step_and_their_figures_say_so() {
    use danced::legs::contacts::{self, ContactOptions, PhaseKind};
    let g = mocap::load_library(&[shared("motion/cmu-salsa")], &salsa_options()).unwrap();
    let o = ContactOptions::default();
    if std::env::var_os("DANCED_TRACE_FEET").is_some() {
        // By eye: foot heights over the floor (body heights ×100) and contacts, 10 Hz, 6 s.
        let c = &g.clips[0];
        let down = contacts::contacts(&c.poses, c.frame_time_s, &o);
        let floor = c
            .poses
            .iter()
            .map(|p| p.at(BodyPart::LeftFoot).y.min(p.at(BodyPart::RightFoot).y))
            .fold(f32::MAX, f32::min);
        for k in (0..360).step_by(6) {
            let (l, r) = (
                c.poses[k].at(BodyPart::LeftFoot),
                c.poses[k].at(BodyPart::RightFoot),
            );
            eprintln!(
                "{:5.1} s  L {:5.1} {}  R {:5.1} {}",
                k as f64 * c.frame_time_s,
                100.0 * (l.y - floor),
                if down[k][0] { "down" } else { " UP " },
                100.0 * (r.y - floor),
                if down[k][1] { "down" } else { " UP " }
            );
        }
    }
    for c in &g.clips {
        let dur = c.poses.len() as f64 * c.frame_time_s;
        let down = contacts::contacts(&c.poses, c.frame_time_s, &o);
        for foot in 0..2 {
            // lifts: up stretches that start after a down one
            let mut lifts = Vec::new();
            let mut k = 1;
            while k < down.len() {
                if down[k - 1][foot] && !down[k][foot] {
                    let a = k;
                    while k < down.len() && !down[k][foot] {
                        k += 1;
                    }
                    lifts.push((k - a) as f64 * c.frame_time_s);
                }
                k += 1;
            }
            lifts.sort_by(f64::total_cmp);
            let per_beat = lifts.len() as f64 / (dur * 160.0 / 60.0);
            let median = lifts.get(lifts.len() / 2).copied().unwrap_or(0.0);
            eprintln!(
                "{} foot {}: {} lifts in {dur:.1} s ({per_beat:.2} per beat at 160 BPM), median {median:.2} s",
                c.name,
                ["left", "right"][foot],
                lifts.len()
            );
            assert!(
                per_beat > 0.15 && per_beat < 1.0,
                "{} foot {foot}: {per_beat:.2} lifts per beat",
                c.name
            );
            assert!(
                median > 0.15 && median < 1.2,
                "{}: median lift {median:.2} s",
                c.name
            );
        }
    }
    let total: f64 = (0..g.figures.len()).map(|i| g.duration_s(i)).sum();
    let step: f64 = g
        .figures
        .iter()
        .map(|f| f.legs.time_in()[PhaseKind::Step.index()])
        .sum();
    let with_steps = g
        .figures
        .iter()
        .filter(|f| f.legs.phases.iter().any(|p| p.kind == PhaseKind::Step))
        .count();
    eprintln!(
        "step time {:.0}% of {total:.0} s; {with_steps} of {} figures step",
        100.0 * step / total,
        g.figures.len()
    );
    assert!(
        step / total > 0.3,
        "steps {:.0}% of the time",
        100.0 * step / total
    );
    assert!(
        with_steps * 2 > g.figures.len(),
        "{with_steps} of {} figures step",
        g.figures.len()
    );
}
