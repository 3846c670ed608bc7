//! What undo holds: 50 steps of plans, never meshes or partitions, measured by a
//! counting allocator (this binary's only test, so nothing else allocates while it
//! measures). The worst plans a session makes: a full plan of 64 operations edited 50
//! times, 50 drags of a bent grid and 50 moves of a surface tool, each prepared (BVH)
//! at every step as the pen's hover test and the partition job prepare it. Undo steps
//! must not keep those prepared surfaces (they are rebuilt when a step comes back), and
//! a surface's triangles are held once, not once a step.

use std::alloc::System;

use stats_alloc::{Region, StatsAlloc, INSTRUMENTED_SYSTEM};

use resect::geom::TriSurface;
use resect::partition::surface_tool::{GridTool, Placement, SurfaceTool};
use resect::partition::Tool;
use resect::plan::{History, Plan, MAX_OPS, MAX_UNDO_STEPS};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// A full plan: `MAX_OPS` spheres and planes in the trunk.
fn full_plan() -> Plan {
    let tools = (0..MAX_OPS)
        .map(|k| match k % 2 {
            0 => Tool::Sphere {
                center: [k as f64, 0.0, 0.0],
                radius: 3.0,
            },
            _ => Tool::Plane {
                point: [0.0, k as f64, 0.0],
                normal: [0.0, 1.0, 0.2],
            },
        })
        .collect();
    Plan::from_tools(tools).unwrap()
}

/// Bytes `make` leaves live, measured after it returns what it built (the
/// scratch it dropped is not counted).
fn held_by<T>(make: impl FnOnce() -> T) -> (T, usize) {
    let region = Region::new(GLOBAL);
    let t = make();
    let c = region.change();
    // stats_alloc counts a realloc's growth or shrink in these two as well.
    let live = c.bytes_allocated as isize - c.bytes_deallocated as isize;
    (t, live.max(0) as usize)
}

/// 50 edits of a full plan: each moves one sphere.
fn full_plan_edits() -> History {
    let mut h = History::new(full_plan());
    for step in 0..MAX_UNDO_STEPS {
        h.edit(|p| {
            if let Tool::Sphere { radius, .. } = &mut p.ops[2 * (step % 32)].tool {
                *radius += 0.5;
            }
            Ok::<_, ()>(())
        })
        .unwrap();
    }
    h
}

/// 50 drags of a 32 × 32 grid being placed, its surface prepared at every step.
fn grid_drags() -> History {
    let grid = GridTool::flat([0.0; 3], [0.0, 0.0, 1.0], 100.0, 80.0, 32);
    let mut h = History::new(Plan {
        pending: Some(Tool::Grid(grid)),
        ..Plan::default()
    });
    for step in 0..MAX_UNDO_STEPS {
        h.begin_drag();
        for motion in 0..3 {
            let plan = h.current_mut();
            let Some(Tool::Grid(g)) = &plan.pending else {
                unreachable!("the grid stays pending")
            };
            let k = (step * 37) % (32 * 32);
            let moved = g.dragged(k, [0.0, 0.0, 0.5 + motion as f64], 20.0);
            plan.pending = Some(Tool::Grid(moved));
            let _ = plan.pending.as_ref().unwrap().surface();
        }
        h.end_drag();
    }
    h
}

/// 50 moves of a surface tool (a 2,000-triangle sphere) being placed, prepared at
/// every step.
fn surface_moves() -> History {
    let sphere = TriSurface::geodesic_sphere([0.0; 3], 10.0, 10);
    let tool = SurfaceTool::new("sphere".into(), Placement::IDENTITY, sphere);
    let mut h = History::new(Plan {
        pending: Some(Tool::Surface(tool)),
        ..Plan::default()
    });
    for step in 0..MAX_UNDO_STEPS {
        h.begin_drag();
        let plan = h.current_mut();
        let Some(Tool::Surface(t)) = &plan.pending else {
            unreachable!("the surface stays pending")
        };
        let moved = t.with_placement(Placement {
            translation: [step as f64 + 1.0, 0.0, 0.0],
            ..Placement::IDENTITY
        });
        plan.pending = Some(Tool::Surface(moved));
        let _ = plan.pending.as_ref().unwrap().surface();
        h.end_drag();
    }
    h
}

#[test]
fn fifty_undo_steps_hold_plans_only_and_no_prepared_surfaces() {
    // Warm up what allocates once per process (rayon's pool, thread locals).
    let _ = grid_drags();
    let (h, full) = held_by(full_plan_edits);
    assert_eq!(h.depth(), (MAX_UNDO_STEPS, 0));
    let (g, grid) = held_by(grid_drags);
    assert_eq!(g.depth(), (MAX_UNDO_STEPS, 0));
    let (m, moves) = held_by(surface_moves);
    assert_eq!(m.depth(), (MAX_UNDO_STEPS, 0));
    let sphere = TriSurface::geodesic_sphere([0.0; 3], 10.0, 10);
    let triangles = sphere.positions.len() * 24 + sphere.triangles.len() * 12;
    // One prepared grid surface, to compare with.
    let (surface, prepared) = held_by(|| {
        let grid = GridTool::flat([0.0; 3], [0.0, 0.0, 1.0], 100.0, 80.0, 32);
        Tool::Grid(grid).surface().unwrap()
    });
    println!(
        "undo, {MAX_UNDO_STEPS} steps: full plan of {MAX_OPS} ops {full} B; \
         32x32 grid drags {grid} B; one prepared grid surface {prepared} B; \
         surface moves {moves} B (its triangles: {triangles} B)"
    );
    // The triangles once (shared by every step), the current plan's prepared
    // surface, and the steps' plans.
    assert!(
        moves < 3 * triangles + 2 * prepared,
        "surface moves hold {moves} B: the triangles ({triangles} B) more than once"
    );
    // Plans: a few hundred bytes per operation, 51 copies (the current plan too).
    let per_op = full / ((MAX_UNDO_STEPS + 1) * MAX_OPS);
    assert!(per_op < 400, "{per_op} B per operation per step");
    assert!(full < 2 << 20, "{full} B for 50 steps of a full plan");
    // The grid's control points (24 B each) per step, plus one prepared surface
    // (the current plan's): undo steps keep no prepared surface of their own.
    let points = (MAX_UNDO_STEPS + 1) * 32 * 32 * 24;
    assert!(
        grid < points + 2 * prepared,
        "grid drags hold {grid} B: more than their points ({points} B) and one \
         prepared surface ({prepared} B)"
    );
    drop(surface);
    // Undo brings a step back whole: its surface is prepared again on demand.
    let mut g = g;
    assert!(g.undo());
    let Some(t @ Tool::Grid(_)) = &g.plan().pending else {
        panic!("the grid is still pending after undo")
    };
    assert!(t.surface().unwrap().triangle_count() > 0);
}
