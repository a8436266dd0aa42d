//! BVH text for a figure: the hierarchy of [`JOINTS`] and one line of channel values per frame,
//! with fixed formatting (no timestamps, no locale), so the output is the same on every run.

use std::fmt::Write;

use super::body::{Frame, JOINTS};

/// Writes a number with `decimals` places, never as `-0.000`.
fn num(out: &mut String, x: f64, decimals: usize) {
    let s = format!("{x:.decimals$}");
    if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
        out.push_str(&s[1..]);
    } else {
        out.push_str(&s);
    }
}

fn vec3(out: &mut String, v: [f64; 3]) {
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        num(out, *x, 4);
    }
}

fn hierarchy(out: &mut String, joint: usize, depth: usize) {
    let pad = "  ".repeat(depth);
    let jt = &JOINTS[joint];
    if jt.parent.is_none() {
        let _ = writeln!(out, "ROOT {}", jt.name);
    } else {
        let _ = writeln!(out, "{pad}JOINT {}", jt.name);
    }
    let _ = writeln!(out, "{pad}{{");
    out.push_str(&format!("{pad}  OFFSET "));
    vec3(out, jt.offset);
    out.push('\n');
    if jt.parent.is_none() {
        let _ = writeln!(
            out,
            "{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
        );
    } else {
        let _ = writeln!(out, "{pad}  CHANNELS 3 Zrotation Xrotation Yrotation");
    }
    for (child, c) in JOINTS.iter().enumerate() {
        if c.parent == Some(joint) {
            hierarchy(out, child, depth + 1);
        }
    }
    if let Some(end) = jt.end {
        let _ = writeln!(out, "{pad}  End Site");
        let _ = writeln!(out, "{pad}  {{");
        out.push_str(&format!("{pad}    OFFSET "));
        vec3(out, end);
        out.push('\n');
        let _ = writeln!(out, "{pad}  }}");
    }
    let _ = writeln!(out, "{pad}}}");
}

/// The BVH file for the frames of one figure at `fps`.
pub fn write(frames: &[Frame], fps: u32) -> String {
    let mut out = String::from("HIERARCHY\n");
    hierarchy(&mut out, 0, 0);
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {:.6}",
        frames.len(),
        1.0 / fps as f64
    );
    // Unwrap every angle against the previous frame, so a channel never jumps by 360 degrees.
    let mut prev: Option<[[f64; 3]; 21]> = None;
    for f in frames {
        let mut e = f.euler_zxy_deg();
        if let Some(p) = prev {
            for (a, b) in e.iter_mut().flatten().zip(p.iter().flatten()) {
                *a += 360.0 * ((*b - *a) / 360.0).round();
            }
        }
        prev = Some(e);
        vec3(&mut out, f.root.to_array());
        for a in e.iter().flatten() {
            out.push(' ');
            num(&mut out, *a, 3);
        }
        out.push('\n');
    }
    out
}
