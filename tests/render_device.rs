//! Device selection and the errors a user sees when Vulkan is missing.

mod support;

use resect::render::{RenderError, Renderer, RendererOptions, Validation};

#[test]
fn missing_vulkan_loader_names_the_debian_packages() {
    // Runs everywhere: it points the loader path at a file that does not exist.
    let error = Renderer::new(RendererOptions {
        vulkan_library: Some("/nonexistent/libvulkan.so.1".into()),
        validation: Validation::Off,
        ..Default::default()
    })
    .err()
    .expect("no loader, no renderer");
    let message = error.to_string();
    assert!(matches!(error, RenderError::NoVulkan { .. }), "{error:?}");
    assert!(!message.contains('\n'), "one line: {message}");
    assert!(
        message.contains("mesa-vulkan-drivers libvulkan1"),
        "{message}"
    );
}

#[test]
fn gpu_name_override_that_matches_nothing_lists_the_devices() {
    let Some(renderer) = support::renderer() else {
        return;
    };
    let name = renderer.device_info().name.clone();
    drop(renderer);
    let error = Renderer::new(RendererOptions {
        gpu_name: Some("no-such-gpu-7f3a".into()),
        validation: Validation::Off,
        ..Default::default()
    })
    .err()
    .expect("nothing matches");
    let message = error.to_string();
    assert!(
        message.contains("no-such-gpu-7f3a") && message.contains(&name),
        "{message}"
    );

    // A case-insensitive substring of the real name picks it.
    let pick = name.to_uppercase().chars().take(4).collect::<String>();
    let renderer = Renderer::new(RendererOptions {
        gpu_name: Some(pick),
        validation: Validation::Off,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(renderer.device_info().name, name);
}

#[test]
fn device_reports_vulkan_1_3_and_msaa() {
    let Some(renderer) = support::renderer() else {
        return;
    };
    let info = renderer.device_info();
    eprintln!("{info:?}, msaa {}×", renderer.msaa_samples());
    assert!(info.api_version.starts_with("1.3") || info.api_version.starts_with("1.4"));
    assert!([1, 4].contains(&renderer.msaa_samples()));
    if info.name.contains("llvmpipe") {
        assert!(info.multiview, "lavapipe offers multiview: {info:?}");
    }
    support::assert_validation_clean(&renderer);
}

#[test]
fn renderer_can_move_to_a_render_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Renderer>();
    assert_send::<resect::render::Frame>();
}
