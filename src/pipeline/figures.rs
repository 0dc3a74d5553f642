//! The figures of run results, as [`Figure`] descriptions that `io::plot` renders: kr and
//! recovery curves of `porekit relperm`, the convergence history of `porekit flow`.

use crate::analysis::relperm::KrCrossing;
use crate::io::plot::{Axis, Figure, Mark, Panel, Series, Style};
use crate::math::Real;
use crate::units::Units;

/// How a run ended, as a figure title states it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunStatus {
    pub converged: bool,
    pub interrupted: bool,
}

impl RunStatus {
    /// `base`, followed by "not converged" and "interrupted" where they hold.
    fn title(self, base: &str) -> String {
        let mut notes = Vec::new();
        if !self.converged {
            notes.push("not converged");
        }
        if self.interrupted {
            notes.push("interrupted");
        }
        if notes.is_empty() {
            base.to_string()
        } else {
            format!("{base}: {}", notes.join(", "))
        }
    }
}

/// The measured end of a displacement: the residual saturation of the displaced phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndPoint {
    /// Wetting saturation at the end of the run.
    pub saturation_wetting: Real,
    /// Whether the wetting phase is the displaced one (drainage: `S_wr`; else `S_or`).
    pub wetting_displaced: bool,
    /// Relative permeability of the invading phase there.
    pub kr_invading: Real,
}

/// What the kr figure shows.
#[derive(Clone, Debug, PartialEq)]
pub struct KrCurves {
    /// "drainage", "imbibition" or "steady-state".
    pub process: String,
    /// `(S_w, kr_w, kr_nw)` of each measurement, drawn in this order: the displacement's
    /// samples after the start (the pre-flow state has no flow, so no kr), or the
    /// steady-state saturations.
    pub points: Vec<(Real, Real, Real)>,
    pub end_point: Option<EndPoint>,
    pub crossing: Option<KrCrossing>,
    /// Log scale for kr (non-positive values are left out).
    pub log: bool,
    pub status: RunStatus,
}

/// kr_w and kr_nw against S_w on [0, 1], with markers on the measurements; kr on [0, 1]
/// (widened to show a kr above 1 or below 0) or in decades on a log axis. The end point and the last
/// crossing are marked.
pub fn kr_figure(c: &KrCurves) -> Figure {
    let curve = |label: &str, kr: fn(&(Real, Real, Real)) -> Real| Series {
        label: label.into(),
        points: c.points.iter().map(|p| (p.0, kr(p))).collect(),
        style: Style::LineMarkers,
    };
    let kr = || {
        c.points
            .iter()
            .flat_map(|p| [p.1, p.2])
            .filter(|v| v.is_finite())
    };
    let (lowest, highest) = (kr().fold(0.0, Real::min), kr().fold(1.0, Real::max));
    let mut marks = Vec::new();
    if let Some(e) = c.end_point {
        let (name, value, invader) = if e.wetting_displaced {
            ("S_wr", e.saturation_wetting, "kr_nw")
        } else {
            ("S_or", 1.0 - e.saturation_wetting, "kr_w")
        };
        marks.push(Mark::Vertical {
            x: e.saturation_wetting,
            label: format!("{name} = {value:.3}, {invader} = {:.3}", e.kr_invading),
        });
    }
    if let Some(x) = c.crossing {
        marks.push(Mark::Point {
            at: (x.saturation_wetting, x.kr),
            label: format!(
                "crossing S_w = {:.3}, kr = {:.3}",
                x.saturation_wetting, x.kr
            ),
        });
    }
    Figure {
        title: c
            .status
            .title(&format!("relative permeability ({})", c.process)),
        panels: vec![Panel {
            x: Axis {
                label: "wetting saturation S_w".into(),
                range: Some((0.0, 1.0)),
                log: false,
            },
            y: Axis {
                label: "relative permeability kr".into(),
                range: (!c.log).then_some((lowest, highest)),
                log: c.log,
            },
            series: vec![curve("kr_w", |p| p.1), curve("kr_nw", |p| p.2)],
            marks,
        }],
    }
}

/// Recovery factor of the displaced phase on [0, 1] against pore volumes injected, from
/// `(PVI, recovery factor)` points.
pub fn recovery_figure(process: &str, points: Vec<(Real, Real)>, status: RunStatus) -> Figure {
    Figure {
        title: status.title(&format!("recovery ({process})")),
        panels: vec![Panel {
            x: Axis {
                label: "pore volumes injected (PVI)".into(),
                range: None,
                log: false,
            },
            y: Axis {
                label: "recovery factor".into(),
                range: Some((0.0, 1.0)),
                log: false,
            },
            series: vec![Series {
                label: "displaced fluid recovered".into(),
                points,
                style: Style::LineMarkers,
            }],
            marks: Vec::new(),
        }],
    }
}

fn tolerance_label(tolerance: Real) -> String {
    format!("tolerance {tolerance:.0e}")
}

/// A steady solve's history: the relative residual on a log axis against the iteration with
/// the tolerance line and, where the method forms one, k against the iteration below.
/// `history` is `(iteration, relative residual, k)`, k in `units`.
pub fn steady_convergence_figure(
    title: &str,
    history: &[(usize, Real, Option<Real>)],
    tolerance: Real,
    status: RunStatus,
    units: Units,
) -> Figure {
    let iteration = || Axis {
        label: "iteration".into(),
        range: None,
        log: false,
    };
    let mut panels = vec![Panel {
        x: iteration(),
        y: Axis {
            label: "relative residual |b - Ax| / |b|".into(),
            range: None,
            log: true,
        },
        series: vec![Series {
            label: "residual".into(),
            points: history.iter().map(|h| (h.0 as Real, h.1)).collect(),
            style: Style::Line,
        }],
        marks: vec![Mark::Horizontal {
            y: tolerance,
            label: tolerance_label(tolerance),
        }],
    }];
    let k: Vec<(Real, Real)> = history
        .iter()
        .filter_map(|h| h.2.map(|k| (h.0 as Real, k)))
        .collect();
    if !k.is_empty() {
        panels.push(Panel {
            x: iteration(),
            y: permeability_axis(units),
            series: vec![Series {
                label: "k".into(),
                points: k,
                style: Style::Line,
            }],
            marks: Vec::new(),
        });
    }
    Figure {
        title: status.title(title),
        panels,
    }
}

/// A Lagrangian run's history: k against the step, with the band of the final k ± the
/// relative tolerance that the steady-state test applies to window means. `history` is
/// `(step, k)`, k in `units`.
pub fn lagrangian_convergence_figure(
    title: &str,
    history: &[(usize, Real)],
    tolerance: Real,
    status: RunStatus,
    units: Units,
) -> Figure {
    let marks = match history.last() {
        Some(&(_, k)) if k.is_finite() => [1.0 + tolerance, 1.0 - tolerance]
            .into_iter()
            .enumerate()
            .map(|(i, f)| Mark::Horizontal {
                y: k * f,
                label: if i == 0 {
                    format!("final k ± {}", tolerance_label(tolerance))
                } else {
                    String::new()
                },
            })
            .collect(),
        _ => Vec::new(),
    };
    Figure {
        title: status.title(title),
        panels: vec![Panel {
            x: Axis {
                label: "step".into(),
                range: None,
                log: false,
            },
            y: permeability_axis(units),
            series: vec![Series {
                label: "k".into(),
                points: history.iter().map(|h| (h.0 as Real, h.1)).collect(),
                style: Style::Line,
            }],
            marks,
        }],
    }
}

/// The k axis, labelled in the run's units (`m^2`, or `length^2` in reduced units).
fn permeability_axis(units: Units) -> Axis {
    Axis {
        label: format!("permeability k ({})", units.label("m^2")),
        range: None,
        log: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::plot::svg_texts;

    const DONE: RunStatus = RunStatus {
        converged: true,
        interrupted: false,
    };

    fn drainage(log: bool, status: RunStatus) -> KrCurves {
        KrCurves {
            process: "drainage".into(),
            points: vec![
                (0.9, 0.7, 0.01),
                (0.7, 0.35, 0.1),
                (0.5, 0.12, 0.3),
                (0.35, 0.02, 0.5),
            ],
            end_point: Some(EndPoint {
                saturation_wetting: 0.35,
                wetting_displaced: true,
                kr_invading: 0.5,
            }),
            crossing: Some(KrCrossing {
                saturation_wetting: 0.62,
                saturation_invading: Some(0.38),
                kr: 0.2,
                crossings: 1,
            }),
            log,
            status,
        }
    }

    fn has(svg: &str, text: &str) -> bool {
        svg_texts(svg).contains(&text)
    }

    /// The x positions of the SVG's `<circle>` elements.
    fn circle_xs(svg: &str) -> Vec<f64> {
        svg.match_indices("<circle")
            .map(|(i, _)| {
                let rest = &svg[i..];
                let at = rest.find("cx=\"").unwrap() + 4;
                let end = rest[at..].find('"').unwrap();
                rest[at..at + end].parse().unwrap()
            })
            .collect()
    }

    #[test]
    fn kr_figure_has_unit_axes_markers_end_point_and_crossing() {
        let curves = drainage(false, DONE);
        let svg = kr_figure(&curves).to_svg().unwrap();
        assert!(has(&svg, "relative permeability (drainage)"), "{svg}");
        assert!(!svg.contains("not converged"));
        for text in [
            "wetting saturation S_w",
            "relative permeability kr",
            "kr_w",
            "kr_nw",
            "S_wr = 0.350, kr_nw = 0.500",
            "crossing S_w = 0.620, kr = 0.200",
        ] {
            assert!(has(&svg, text), "no {text}");
        }
        // x and y both run 0 to 1: the tick labels 0, 0.2, ..., 1 appear.
        for tick in ["0", "0.2", "0.8", "1"] {
            assert!(has(&svg, tick), "no tick {tick}");
        }
        // One marker per sample and curve, and the crossing's ring.
        let xs = circle_xs(&svg);
        assert_eq!(xs.len(), 2 * curves.points.len() + 1);
        // The x axis spans S_w 0..1: the markers at S_w 0.9 and 0.35 lie 0.55 of the plot
        // width apart, the same for both curves.
        let (hi, lo) = (xs[0], xs[3]);
        assert!(hi > lo && (xs[4] - hi).abs() < 1.0 && (xs[7] - lo).abs() < 1.0);
    }

    #[test]
    fn kr_figure_titles_state_not_converged_and_interrupted() {
        let stopped = RunStatus {
            converged: false,
            interrupted: true,
        };
        let svg = kr_figure(&drainage(false, stopped)).to_svg().unwrap();
        assert!(
            has(
                &svg,
                "relative permeability (drainage): not converged, interrupted"
            ),
            "{svg}"
        );
        let open = RunStatus {
            converged: false,
            interrupted: false,
        };
        assert_eq!(
            open.title("recovery (imbibition)"),
            "recovery (imbibition): not converged"
        );
    }

    #[test]
    fn log_kr_axis_runs_in_decades_and_drops_zero_kr() {
        let mut curves = drainage(true, DONE);
        curves.points.push((0.3, 0.0, 0.55));
        let svg = kr_figure(&curves).to_svg().unwrap();
        // kr from 0.01 to 0.7: decades 1e-2..1; the zero kr_w has no marker.
        for tick in ["0.01", "0.1", "1"] {
            assert!(has(&svg, tick), "no tick {tick}");
        }
        assert_eq!(circle_xs(&svg).len(), 2 * curves.points.len() - 1 + 1);
    }

    #[test]
    fn imbibition_end_point_is_the_residual_oil() {
        let mut curves = drainage(false, DONE);
        curves.process = "imbibition".into();
        curves.end_point = Some(EndPoint {
            saturation_wetting: 0.75,
            wetting_displaced: false,
            kr_invading: 0.3,
        });
        let svg = kr_figure(&curves).to_svg().unwrap();
        assert!(has(&svg, "S_or = 0.250, kr_w = 0.300"), "{svg}");
    }

    #[test]
    fn recovery_is_against_pore_volumes_injected() {
        let points = vec![(0.0, 0.0), (0.5, 0.4), (1.0, 0.6), (2.0, 0.65)];
        let status = RunStatus {
            converged: false,
            interrupted: false,
        };
        let svg = recovery_figure("drainage", points.clone(), status)
            .to_svg()
            .unwrap();
        assert!(has(&svg, "recovery (drainage): not converged"));
        assert!(has(&svg, "pore volumes injected (PVI)"));
        assert!(has(&svg, "recovery factor"));
        assert!(!svg.contains("time"));
        assert_eq!(circle_xs(&svg).len(), points.len());
    }

    #[test]
    fn steady_convergence_has_residual_and_k_panels_and_the_tolerance() {
        let history: Vec<(usize, Real, Option<Real>)> = (0..40)
            .map(|i| {
                let r = 10f64.powf(-(i as Real) / 8.0);
                (i, r, (i % 5 == 0).then_some(1e-12 * (1.0 - r)))
            })
            .collect();
        let status = RunStatus {
            converged: false,
            interrupted: false,
        };
        let figure =
            steady_convergence_figure("steady solve along x", &history, 1e-4, status, Units::Si);
        assert_eq!(figure.panels.len(), 2);
        let svg = figure.to_svg().unwrap();
        assert!(has(&svg, "steady solve along x: not converged"));
        for text in [
            "relative residual |b - Ax| / |b|",
            "permeability k (m^2)",
            "tolerance 1e-4",
            "iteration",
        ] {
            assert!(has(&svg, text), "no {text}");
        }
        // Without any k the second panel is left out.
        let no_k: Vec<_> = history.iter().map(|h| (h.0, h.1, None)).collect();
        let figure = steady_convergence_figure("t", &no_k, 1e-4, DONE, Units::Si);
        assert_eq!(figure.panels.len(), 1);
        // Reduced units label k in length^2 and name no SI unit.
        let figure = steady_convergence_figure("t", &history, 1e-4, DONE, Units::Reduced);
        let svg = figure.to_svg().unwrap();
        assert!(has(&svg, "permeability k (length^2)"), "{svg}");
        assert!(!svg.contains("m^2"), "{svg}");
    }

    #[test]
    fn lagrangian_convergence_has_k_against_step_and_the_band() {
        let history: Vec<(usize, Real)> = (0..50)
            .map(|i| (i * 100, 2e-12 * (1.0 - (-(i as Real) / 10.0).exp())))
            .collect();
        let figure = lagrangian_convergence_figure("flow along x", &history, 1e-3, DONE, Units::Si);
        let Mark::Horizontal { y, .. } = figure.panels[0].marks[0] else {
            panic!("{:?}", figure.panels[0].marks);
        };
        assert!((y / history[49].1 - 1.001).abs() < 1e-12);
        let svg = figure.to_svg().unwrap();
        assert!(has(&svg, "flow along x") && has(&svg, "step"));
        assert!(has(&svg, "final k ± tolerance 1e-3"), "{svg}");
        assert!(has(&svg, "permeability k (m^2)"), "{svg}");
        let figure =
            lagrangian_convergence_figure("flow along x", &history, 1e-3, DONE, Units::Reduced);
        let svg = figure.to_svg().unwrap();
        assert!(
            has(&svg, "permeability k (length^2)") && !svg.contains("m^2"),
            "{svg}"
        );
    }
}
