//! The road markings of the static scene, arm by arm: the double yellow centre line,
//! edge lines, dashed lines between lanes, the stop line and the crosswalk before it.

use super::layout::{Arm, CROSSWALK_M};
use super::scene::{ROAD_BEYOND_FAR_M, SceneDraw, bgr, fill, stripe, uniform_in};
use opencv::core::{Mat, Scalar};
use std::ops::Range;

/// White paint, BGR levels.
const WHITE_BGR: [f64; 3] = [214.0, 218.0, 220.0];

/// Yellow paint, BGR levels.
const YELLOW_BGR: [f64; 3] = [40.0, 180.0, 214.0];

/// Each yellow centre line's offset from the arm's axis, m (one on each side).
const CENTRE_LINE_OFFSET_M: f64 = 0.15;

/// A yellow centre line's width, m.
const CENTRE_LINE_WIDTH_M: f64 = 0.12;

/// How far inside the carriageway's edge the edge lines lie, m.
const EDGE_LINE_INSET_M: f64 = 0.25;

/// The width of the edge lines and of the dashed lines between lanes, m.
const LANE_LINE_WIDTH_M: f64 = 0.15;

/// Where the dashed lines start past the stop line, m.
const DASH_START_M: f64 = 2.0;

/// A dash's length, m.
const DASH_LENGTH_M: f64 = 3.0;

/// From one dash's start to the next, m (3 m on, 9 m off).
const DASH_PERIOD_M: f64 = 12.0;

/// Where the stop line's centre lies past the stop radius, m.
const STOP_LINE_SETBACK_M: f64 = 0.25;

/// The stop line's start beyond the centre line, m.
const STOP_LINE_FROM_CENTRE_M: f64 = 0.3;

/// How far short of the carriageway's edge the stop line ends, m.
const STOP_LINE_EDGE_GAP_M: f64 = 0.2;

/// The stop line's width, m.
const STOP_LINE_WIDTH_M: f64 = 0.45;

/// The gap between the crosswalk and the stop line, m.
const CROSSWALK_GAP_M: f64 = 1.0;

/// How far inside the carriageway's edges the crosswalk's bars start and end, m.
const CROSSWALK_INSET_M: f64 = 0.4;

/// A crosswalk bar's width, m.
const CROSSWALK_BAR_WIDTH_M: f64 = 0.5;

/// From one crosswalk bar's centre to the next, m.
const CROSSWALK_BAR_PITCH_M: f64 = 1.1;

/// A crosswalk bar's colour before its wear, BGR levels.
const CROSSWALK_BGR: [f64; 3] = [200.0, 205.0, 206.0];

/// The wear of a crosswalk bar: what is added to its blue, levels.
const CROSSWALK_WEAR_LEVELS: Range<f64> = -12.0..8.0;

/// Every arm's markings, from the stop line out to past the canvas.
pub(super) fn draw_markings(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    let layout = d.layout;
    let far = layout.r_far + ROAD_BEYOND_FAR_M;
    for arm in &layout.arms {
        draw_long_lines(d, canvas, arm, far)?;
        draw_lane_dashes(d, canvas, arm, far)?;
        draw_stop_line(d, canvas, arm)?;
        draw_crosswalk(d, canvas, arm)?;
    }
    Ok(())
}

/// The double yellow centre line and the edge lines, from the stop radius to `far`.
fn draw_long_lines(d: &SceneDraw, canvas: &mut Mat, arm: &Arm, far: f64) -> opencv::Result<()> {
    let r0 = arm.r_stop;
    for off in [-CENTRE_LINE_OFFSET_M, CENTRE_LINE_OFFSET_M] {
        fill(
            canvas,
            &d.frame,
            &stripe(arm.point(r0, off), arm.point(far, off), CENTRE_LINE_WIDTH_M),
            bgr(YELLOW_BGR),
        )?;
    }
    for off in [
        arm.in_width() - EDGE_LINE_INSET_M,
        -arm.out_width() + EDGE_LINE_INSET_M,
    ] {
        fill(
            canvas,
            &d.frame,
            &stripe(arm.point(r0, off), arm.point(far, off), LANE_LINE_WIDTH_M),
            bgr(WHITE_BGR),
        )?;
    }
    Ok(())
}

/// Dashed lines between the lanes of one direction.
fn draw_lane_dashes(d: &SceneDraw, canvas: &mut Mat, arm: &Arm, far: f64) -> opencv::Result<()> {
    let r0 = arm.r_stop;
    let dashes =
        |lanes: u32, sign: f64| (1..lanes).map(move |k| sign * k as f64 * arm.spec.lane_width_m);
    for off in dashes(arm.spec.lanes_in, 1.0).chain(dashes(arm.spec.lanes_out, -1.0)) {
        let mut r = r0 + DASH_START_M;
        while r < far {
            fill(
                canvas,
                &d.frame,
                &stripe(
                    arm.point(r, off),
                    arm.point(r + DASH_LENGTH_M, off),
                    LANE_LINE_WIDTH_M,
                ),
                bgr(WHITE_BGR),
            )?;
            r += DASH_PERIOD_M;
        }
    }
    Ok(())
}

/// The stop line across the entry lanes.
fn draw_stop_line(d: &SceneDraw, canvas: &mut Mat, arm: &Arm) -> opencv::Result<()> {
    let r0 = arm.r_stop;
    fill(
        canvas,
        &d.frame,
        &stripe(
            arm.point(r0 + STOP_LINE_SETBACK_M, STOP_LINE_FROM_CENTRE_M),
            arm.point(
                r0 + STOP_LINE_SETBACK_M,
                arm.in_width() - STOP_LINE_EDGE_GAP_M,
            ),
            STOP_LINE_WIDTH_M,
        ),
        bgr(WHITE_BGR),
    )
}

/// The crosswalk's bars in front of the stop line, across the whole road, each a little
/// worn.
fn draw_crosswalk(d: &mut SceneDraw, canvas: &mut Mat, arm: &Arm) -> opencv::Result<()> {
    let r0 = arm.r_stop;
    let (a, b) = (r0 - CROSSWALK_GAP_M - CROSSWALK_M, r0 - CROSSWALK_GAP_M);
    let mut off = -arm.out_width() + CROSSWALK_INSET_M;
    while off < arm.in_width() - CROSSWALK_INSET_M {
        let worn = Scalar::new(
            CROSSWALK_BGR[0] + uniform_in(&mut d.rng, CROSSWALK_WEAR_LEVELS),
            CROSSWALK_BGR[1],
            CROSSWALK_BGR[2],
            0.0,
        );
        fill(
            canvas,
            &d.frame,
            &stripe(arm.point(a, off), arm.point(b, off), CROSSWALK_BAR_WIDTH_M),
            worn,
        )?;
        off += CROSSWALK_BAR_PITCH_M;
    }
    Ok(())
}
