//! An SVG timeline of a plan that a person can read: the song's beats (ticks, taller when
//! stronger), the dance's moves after time-warping (dots, green on a beat and red off it), the
//! figure boundaries (alternating bands with the figure number) and the playback speed (a line,
//! with the speed limits dashed), in strips of 30 seconds; optionally the accents of the dance as
//! performed (purple triangles: the simulated robot's upper body stopping or turning, from a
//! simulator log), to compare with the planned moves.

use super::{dance_moves, Choreography, SynthError, SynthOptions};
use crate::beats::BeatTrack;
use crate::mocap::MotionGraph;
use plotters::prelude::*;

/// Seconds of song per strip of the timeline.
pub const STRIP_S: f64 = 30.0;

/// Renders the timeline of `plan` as an SVG document.
pub fn plot_svg(
    track: &BeatTrack,
    graph: &MotionGraph,
    plan: &Choreography,
    opts: &SynthOptions,
    title: &str,
) -> Result<String, SynthError> {
    plot_svg_with_accents(track, graph, plan, opts, title, &[])
}

/// [`plot_svg`] with the performed accents (song times, seconds) drawn under the planned moves.
pub fn plot_svg_with_accents(
    track: &BeatTrack,
    graph: &MotionGraph,
    plan: &Choreography,
    opts: &SynthOptions,
    title: &str,
    accents: &[f64],
) -> Result<String, SynthError> {
    let err = |e: &dyn std::fmt::Display| SynthError::Plot {
        message: e.to_string(),
    };
    let dur = plan.duration_s.max(track.duration_s).max(1e-3);
    let strips = (dur / STRIP_S).ceil().max(1.0) as usize;
    let (w, strip_h, head) = (1600u32, 200u32, 48u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, head + strip_h * strips as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (top, body) = root.split_vertically(head);
        let legend = if accents.is_empty() {
            "beats: blue ticks (taller = stronger) · moves: dots, green on a beat, red off it · \
                      speed: black line, limits dashed · figures: bands with the figure number"
        } else {
            "beats: blue ticks · planned moves: dots, green on a beat, red off it · performed \
                      accents: purple triangles · speed: black line · figures: numbered bands"
        };
        let top = top.titled(title, ("sans-serif", 18)).map_err(|e| err(&e))?;
        top.draw(&Text::new(
            legend,
            (10, 0),
            ("sans-serif", 12).into_font().color(&BLACK.mix(0.7)),
        ))
        .map_err(|e| err(&e))?;
        let moves = dance_moves(graph, plan);
        let beats: Vec<f64> = track.beats.iter().map(|b| b.t).collect();
        let on_beat = |t: f64| {
            let i = beats.partition_point(|&b| b < t);
            [i.checked_sub(1), Some(i)]
                .into_iter()
                .flatten()
                .filter_map(|k| beats.get(k))
                .any(|b| (b - t).abs() <= opts.match_window_s + 1e-9)
        };
        for (k, area) in body.split_evenly((strips, 1)).into_iter().enumerate() {
            let (a, b) = (
                k as f64 * STRIP_S,
                ((k + 1) as f64 * STRIP_S).min(dur.max(k as f64 * STRIP_S + 1.0)),
            );
            let mut chart = ChartBuilder::on(&area)
                .margin(6)
                .x_label_area_size(22)
                .y_label_area_size(44)
                .build_cartesian_2d(a..b, 0.0..2.0)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("song time, s")
                .y_desc("speed")
                .y_labels(5)
                .draw()
                .map_err(|e| err(&e))?;
            // Figures: alternating bands at the top, labelled with the figure number.
            for (i, seg) in plan.segments.iter().enumerate() {
                let (s0, s1) = (seg.start_s.max(a), seg.end_s.min(b));
                if s1 <= s0 {
                    continue;
                }
                let colour = if i % 2 == 0 {
                    RGBColor(200, 210, 235)
                } else {
                    RGBColor(235, 215, 190)
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(s0, 1.7), (s1, 1.95)],
                        colour.filled(),
                    )))
                    .map_err(|e| err(&e))?;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(s0, 0.0), (s0, 1.95)],
                        RGBColor(170, 170, 170),
                    )))
                    .map_err(|e| err(&e))?;
                if s1 - s0 > 0.35 {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            format!("{}", seg.figure),
                            (s0 + 0.05, 1.92),
                            ("sans-serif", 11).into_font(),
                        )))
                        .map_err(|e| err(&e))?;
                }
            }
            // Speed limits and normal speed.
            for (y, c) in [
                (opts.min_speed, RED.mix(0.4)),
                (1.0, BLACK.mix(0.3)),
                (opts.max_speed, RED.mix(0.4)),
            ] {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(a, y), (b, y)],
                        4,
                        4,
                        c.stroke_width(1),
                    ))
                    .map_err(|e| err(&e))?;
            }
            // Beats: ticks at the bottom, height by strength.
            chart
                .draw_series(
                    track
                        .beats
                        .iter()
                        .filter(|x| x.t >= a && x.t <= b)
                        .map(|x| {
                            PathElement::new(
                                vec![(x.t, 0.0), (x.t, 0.1 + 0.35 * x.strength as f64)],
                                BLUE.stroke_width(2),
                            )
                        }),
                )
                .map_err(|e| err(&e))?;
            // Moves after warping.
            chart
                .draw_series(
                    moves
                        .iter()
                        .filter(|m| m.0 >= a && m.0 <= b)
                        .map(|&(t, _)| {
                            let c = if on_beat(t) {
                                RGBColor(20, 150, 40)
                            } else {
                                RGBColor(210, 40, 40)
                            };
                            Circle::new((t, 0.55), 3, c.filled())
                        }),
                )
                .map_err(|e| err(&e))?;
            // Accents as performed.
            chart
                .draw_series(
                    accents.iter().filter(|&&t| t >= a && t <= b).map(|&t| {
                        TriangleMarker::new((t, 0.75), 5, RGBColor(130, 40, 170).filled())
                    }),
                )
                .map_err(|e| err(&e))?;
            // Speed along the warp.
            for seg in &plan.segments {
                let pts: Vec<(f64, f64)> = seg
                    .warp
                    .windows(2)
                    .filter(|p| p[1].song_s > p[0].song_s && p[1].song_s >= a && p[0].song_s <= b)
                    .flat_map(|p| {
                        let s = (p[1].local_s - p[0].local_s) / (p[1].song_s - p[0].song_s);
                        [(p[0].song_s.max(a), s), (p[1].song_s.min(b), s)]
                    })
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, BLACK.stroke_width(2)))
                    .map_err(|e| err(&e))?;
            }
        }
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::testutil::*;
    use crate::synth::{plan, Algorithm};

    #[test]
    fn the_timeline_shows_every_beat_move_and_figure() {
        let g = graph(
            &[(2.0, &[0.5, 1.0, 1.5]), (1.5, &[0.7])],
            &[(0, 0), (0, 1), (1, 0)],
        );
        let track = steady(0.5, 40.0, 0.5);
        let opts = SynthOptions::default();
        let p = plan(&track, &g, &opts, Algorithm::Greedy, 0).unwrap();
        let svg = plot_svg(&track, &g, &p, &opts, "test plan").unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..100]);
        assert!(svg.contains("test plan"));
        // Two strips (40 s), each with its axis label.
        assert_eq!(svg.matches("song time, s").count(), 2);
        // One circle per dance move.
        let moves = dance_moves(&g, &p).len();
        assert!(moves > 20);
        assert_eq!(svg.matches("<circle").count(), moves);
        assert!(!svg.contains("performed"));
        let with = plot_svg_with_accents(&track, &g, &p, &opts, "t", &[1.0, 2.0, 35.0]).unwrap();
        assert!(with.contains("performed accents"));
        assert_eq!(with.matches("<circle").count(), moves);
        assert_eq!(
            with.matches("<polygon").count(),
            svg.matches("<polygon").count() + 3
        );
    }
}
