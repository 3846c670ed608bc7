//! Client frame CPU time on a big phantom: idle (cached scene), right after a
//! visibility change (extraction + compaction), and while a partition job runs on the
//! worker. Prints a table and JSON. `cargo run --release --example client_frames -- 1000000`
use std::time::{Duration, Instant};

use resect::app::client::{default_head, default_panel, default_pen, Client, ClientOptions};
use resect::geom::Tolerances;
use resect::interact::panel::Command;
use resect::interact::InputFrame;
use resect::mesh::phantom::{generate, PhantomParams};
use resect::partition::{Partition, Tool};
use resect::plan::{Plan, Visibility};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn p99(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * 0.99).round() as usize]
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(1_000_000, |s| s.parse().expect("a tet count"));
    let ph = generate(&PhantomParams { target_tets: n }).expect("phantom");
    let tets = ph.mesh.tets.len();
    let base = Partition::new(ph.mesh, Tolerances::default()).expect("partition");
    let ops = [
        "plane:0,0,0,1,0,0",
        "plane:36,5,8,0,0.2,1",
        "sphere:33.5,4.8,7.7,30",
    ];
    let plan = Plan::from_tools(ops.iter().map(|s| Tool::parse(s).unwrap()).collect())
        .expect("three operations fit in a plan");
    let mut c = Client::with_plan(base, plan, ClientOptions::default());
    let mut t = 0.0;
    let mut frame = |c: &mut Client| {
        t += 1.0 / 90.0;
        let input = InputFrame {
            t,
            head: Some(default_head()),
            pen: Some(default_pen()),
            panel: Some(default_panel()),
            ..InputFrame::default()
        };
        c.frame(&input, true).cpu_ms
    };
    while !c.up_to_date() {
        frame(&mut c);
        std::thread::sleep(Duration::from_millis(5));
    }
    frame(&mut c);
    let idle: Vec<f64> = (0..200).map(|_| frame(&mut c)).collect();
    let keys: Vec<u64> = c.regions().iter().map(|r| r.key).collect();
    let mut change = Vec::new();
    for k in 0..40 {
        let key = keys[(k / 2) % keys.len()];
        let mode = if k % 2 == 0 {
            Visibility::Hidden
        } else {
            Visibility::Shown
        };
        c.command(Command::SetVisibility { key, mode }, None);
        change.push(frame(&mut c));
    }
    // A fourth cut on the worker; frames go on meanwhile.
    c.command(Command::AddTool(resect::interact::ToolKind::Sphere), None);
    c.command(Command::Partition, None);
    frame(&mut c);
    let mut busy = Vec::new();
    let start = Instant::now();
    while c.jobs_pending() > 0 {
        busy.push(frame(&mut c));
        std::thread::sleep(Duration::from_millis(2));
    }
    let job_ms = start.elapsed().as_secs_f64() * 1e3;
    println!("client frame CPU time, phantom {tets} tets, 3 cuts (ms)");
    println!("| case | frames | median | p99 |");
    println!("|---|---|---|---|");
    for (name, v) in [
        ("idle (cached scene)", &idle),
        ("visibility change", &change),
        ("during a partition job", &busy),
    ] {
        println!(
            "| {name} | {} | {:.3} | {:.3} |",
            v.len(),
            median(v.clone()),
            p99(v.clone())
        );
    }
    println!("job took {job_ms:.0} ms on the worker");
    println!(
        "{}",
        serde_json::json!({
            "tets": tets,
            "idle": {"median": median(idle.clone()), "p99": p99(idle)},
            "visibility_change": {"median": median(change.clone()), "p99": p99(change)},
            "during_job": {"frames": busy.len(), "median": median(busy.clone()), "p99": p99(busy)},
            "job_ms": job_ms,
        })
    );
}
