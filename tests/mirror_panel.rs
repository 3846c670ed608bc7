//! The desktop mirror's panel: drawn flat over a 1600 × 1000 window, docked lower left,
//! every button inside it, a click at a button's centre presses that button, and the
//! renderer draws the panel's image exactly over its rectangle.

mod support;

use resect::app::client::{Client, ClientOptions, FrameOut, PanelSource};
use resect::geom::Tolerances;
use resect::interact::command::{Command, PanelTab};
use resect::interact::desktop::{DesktopEmulation, MouseButton};
use resect::interact::ToolKind;
use resect::mesh::phantom::{generate, PhantomParams};
use resect::partition::Partition;
use resect::partition::Tool;
use resect::plan::Plan;
use resect::render::BACKGROUND_COLOR;
use std::time::{Duration, Instant};

const WINDOW: (u32, u32) = (1600, 1000);

/// A mirror's client and mouse emulation on a small phantom cut by three planes into
/// eight regions (the panel's longest region list), partitioned.
fn mirror() -> (Client, DesktopEmulation) {
    let ph = generate(&PhantomParams { target_tets: 8000 }).unwrap();
    let base = Partition::new(ph.mesh, Tolerances::default()).unwrap();
    let ops = [
        "plane:0,0,0,1,0,0",
        "plane:0,0,0,0,1,0",
        "plane:0,0,0,0,0,1",
    ]
    .map(String::from);
    let plan = Plan::from_tools(Tool::parse_all(&ops).unwrap()).unwrap();
    let mut client = Client::with_plan(base, plan, ClientOptions::default());
    let start = Instant::now();
    while !client.poll_settled() {
        assert!(
            start.elapsed().as_secs() < 120,
            "the partition did not finish"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(client.snapshot().regions.len(), 8);
    let mut emu = DesktopEmulation::default();
    emu.size = WINDOW;
    emu.dock_panel(client.panel().pixels());
    (client, emu)
}

/// One mirror frame at `t`, as `resect mirror` runs it.
fn frame(client: &mut Client, emu: &mut DesktopEmulation, t: f64) -> FrameOut {
    let input = emu.frame(t);
    assert!(input.panel.is_none(), "the mirror tracks no panel");
    let events = emu.take_panel_events();
    let rect = emu.window_panel().unwrap().rect();
    client.frame_with(
        &input,
        PanelSource::Window {
            rect,
            events: &events,
        },
        true,
    )
}

/// The command a click on the named button gives with nothing placed yet and an
/// empty plan (`None`: the button is disabled or not one this test presses).
fn command_of(name: &str) -> Option<Command> {
    for k in ToolKind::ALL {
        if name == format!("tool.{}", k.label().to_lowercase()) {
            return Some(Command::AddTool(k));
        }
    }
    match name {
        "partition" => Some(Command::Partition),
        "discard" => Some(Command::DiscardTool),
        // Refused without a plan file, but the click gives the command.
        "plan.save" => Some(Command::SavePlan),
        "plan.open" => Some(Command::OpenPlan),
        "tab.regions" => Some(Command::ShowTab(PanelTab::Regions)),
        "tab.compare" => Some(Command::ShowTab(PanelTab::Compare)),
        _ => None,
    }
}

#[test]
fn every_button_lies_inside_the_docked_panel_and_a_click_at_its_centre_presses_it() {
    let (mut client, mut emu) = mirror();
    let dock = emu.window_panel().unwrap();
    let [x0, y0, x1, y1] = dock.rect();
    // Flat, whole and in the lower left of the window.
    assert!(x0 >= 0.0 && y0 >= 0.0 && x1 <= WINDOW.0 as f32 && y1 <= WINDOW.1 as f32);
    assert!(
        x1 < WINDOW.0 as f32 / 2.0 && y0 > WINDOW.1 as f32 / 2.0,
        "{:?}",
        dock.rect()
    );
    assert_eq!(
        dock.scale, 1.0,
        "at 1600 × 1000 the panel is drawn pixel for pixel"
    );
    frame(&mut client, &mut emu, 0.0);
    let rects = client.panel().widget_rects();
    let region_buttons = rects
        .iter()
        .filter(|(n, _)| n.starts_with("region."))
        .count();
    assert!(region_buttons >= 3 * 8, "{rects:?}");
    let (pw, ph) = (dock.pixels.0 as f32, dock.pixels.1 as f32);
    for (name, [a, b, c, d]) in &rects {
        assert!(
            *a >= 0.0 && *b >= 0.0 && *c <= pw && *d <= ph,
            "{name} at {:?} lies outside the {pw} × {ph} panel",
            [a, b, c, d]
        );
        let (wa, wb) = dock.to_window((*a, *b));
        let (wc, wd) = dock.to_window((*c, *d));
        assert!(wa >= x0 && wb >= y0 && wc <= x1 && wd <= y1, "{name}");
    }
    let mut pressed = 0;
    let mut t = 0.1;
    for (name, _) in &rects {
        let Some(expected) = command_of(name) else {
            continue;
        };
        let centre = client.panel().widget(name).unwrap();
        let (x, y) = dock.to_window(centre);
        emu.mouse_moved(x, y);
        emu.mouse_button(MouseButton::Left, true);
        let down = frame(&mut client, &mut emu, t);
        emu.mouse_button(MouseButton::Left, false);
        let up = frame(&mut client, &mut emu, t + 0.05);
        t += 0.1;
        let given: Vec<Command> = [down.window_commands, up.window_commands].concat();
        assert_eq!(given, vec![expected], "clicking {name} at {x}, {y}");
        assert!(
            !emu.frame(t).buttons.tip,
            "a click on the panel is not the pen's"
        );
        pressed += 1;
    }
    assert_eq!(
        pressed,
        ToolKind::ALL.len() + 6,
        "every tool, Partition, Discard, Save, Open, Regions, Compare"
    );
    // A click beside the panel goes to the pen, not to the panel.
    emu.mouse_moved(x1 + 20.0, y0 + 20.0);
    emu.mouse_button(MouseButton::Left, true);
    let out = frame(&mut client, &mut emu, t);
    assert!(out.window_commands.is_empty());
    assert!(emu.frame(t + 0.05).buttons.tip);
}

#[test]
fn the_renderer_draws_the_panel_image_over_its_window_rectangle() {
    let Some(mut renderer) = support::renderer() else {
        return;
    };
    let (mut client, mut emu) = mirror();
    let [x0, y0, x1, y1] = emu.window_panel().unwrap().rect().map(|v| v as u32);
    // A few frames: egui's fonts arrive with the first.
    let mut image = None;
    for i in 0..3 {
        let out = frame(&mut client, &mut emu, i as f64 * 0.1);
        image = Some(
            renderer
                .render_offscreen(&out.scene, WINDOW.0, WINDOW.1)
                .unwrap(),
        );
    }
    let image = image.unwrap();
    let to_byte = |c: [f32; 4]| c.map(|v| (v * 255.0).round() as u8);
    // The panel's UI fills its image with egui's dark panel colour.
    let fill = resect::render::egui::Visuals::dark().panel_fill;
    let panel_bg = [fill.r(), fill.g(), fill.b(), 255];
    let scene_bg = to_byte(BACKGROUND_COLOR);
    let near =
        |p: [u8; 4], q: [u8; 4]| p[..3].iter().zip(&q[..3]).all(|(a, b)| a.abs_diff(*b) <= 3);
    // Just inside each corner: the panel's fill; just outside: the scene's background.
    for (x, y) in [
        (x0 + 2, y0 + 2),
        (x1 - 3, y0 + 2),
        (x0 + 2, y1 - 3),
        (x1 - 3, y1 - 3),
    ] {
        assert!(
            near(image.pixel(x, y), panel_bg),
            "{x}, {y}: {:?}",
            image.pixel(x, y)
        );
    }
    // (In the margins of the window's corner, where no organ is drawn.)
    for (x, y) in [(x0 - 3, y0 + 10), (x0 + 10, y1 + 2), (x1 - 10, y1 + 2)] {
        assert!(
            near(image.pixel(x, y), scene_bg),
            "{x}, {y}: {:?}",
            image.pixel(x, y)
        );
    }
    // The whole rectangle is panel: its background or its widgets, none of the scene's.
    let mut scene_inside = 0;
    for y in y0 + 1..y1 - 1 {
        for x in x0 + 1..x1 - 1 {
            scene_inside += usize::from(near(image.pixel(x, y), scene_bg));
        }
    }
    assert_eq!(scene_inside, 0, "scene background inside the panel");
    support::assert_validation_clean(&renderer);
}
