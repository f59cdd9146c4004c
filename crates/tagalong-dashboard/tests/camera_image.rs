//! `GET /api/camera/image` over a real loopback socket: 404 with why before any frame, the
//! newest frame as a decodable image once one is published, encoded once per frame however
//! often it is asked for, and the token rule like every other route.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tagalong_dashboard::test_client::exchange;
use tagalong_dashboard::{Dashboard, DashboardConfig, EncodedImage, RawFrame};

/// `GET path` with the token as a bearer header when given: (status, head, body).
fn get(addr: SocketAddr, path: &str, token: Option<&str>) -> (u16, String, Vec<u8>) {
    let bearer = token.map(|t| format!("Bearer {t}"));
    let headers: Vec<(&str, &str)> = bearer
        .iter()
        .map(|b| ("Authorization", b.as_str()))
        .collect();
    exchange(addr, "GET", path, &headers, "")
}

fn png(f: &RawFrame) -> Result<EncodedImage, String> {
    let img = image::RgbImage::from_raw(f.width, f.height, f.rgb.clone()).ok_or("size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| e.to_string())?;
    Ok(EncodedImage {
        content_type: "image/png",
        bytes,
    })
}

fn frame(w: u32, h: u32, shade: u8) -> RawFrame {
    let mut rgb = vec![shade; (w * h * 3) as usize];
    rgb[0] = 255; // the top-left pixel red
    rgb[1] = 0;
    rgb[2] = 0;
    RawFrame {
        width: w,
        height: h,
        rgb,
    }
}

#[test]
fn the_camera_image_is_404_without_frames_and_the_newest_frame_decodes_once_published() {
    let dash = Dashboard::start(&DashboardConfig {
        addr: "127.0.0.1:0".into(),
        token: None,
    })
    .unwrap();
    let addr = dash.local_addr();
    let (code, _, body) = get(addr, "/api/camera/image", None);
    assert_eq!(code, 404);
    assert!(String::from_utf8_lossy(&body).contains("no camera image yet"));
    // A frame but no codec: 404 that says so.
    let url = dash.publish_frame(frame(8, 6, 40));
    let (code, _, body) = get(addr, &url, None);
    assert_eq!(code, 404);
    assert!(String::from_utf8_lossy(&body).contains("encodes no camera images"));
    dash.set_image_encoder(Arc::new(png));
    let (code, head, body) = get(addr, &url, None);
    assert_eq!(code, 200, "{head}");
    assert!(
        head.contains("image/png") && head.contains("no-store"),
        "{head}"
    );
    let img = image::load_from_memory(&body)
        .expect("a decodable image")
        .to_rgb8();
    assert_eq!(img.dimensions(), (8, 6));
    assert_eq!(img.get_pixel(0, 0).0, [255, 0, 0]);
    assert_eq!(img.get_pixel(3, 3).0, [40, 40, 40]);
    // Asked again: the same frame is not encoded again.
    for _ in 0..5 {
        assert_eq!(get(addr, &url, None).0, 200);
    }
    assert_eq!(dash.stats().image_encodes, 1);
    // A newer frame (after the encode interval) is the one served.
    std::thread::sleep(Duration::from_millis(150));
    let url2 = dash.publish_frame(frame(4, 4, 90));
    assert_ne!(
        url, url2,
        "the URL changes with the frame, so the page reloads it"
    );
    let (_, _, body) = get(addr, &url2, None);
    let img = image::load_from_memory(&body).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (4, 4));
    assert_eq!(dash.stats().image_encodes, 2);
    assert!(dash.stats().image_encode_ns > 0);
}

#[test]
fn the_camera_image_needs_the_token_like_every_route() {
    let dash = Dashboard::start(&DashboardConfig {
        addr: "127.0.0.1:0".into(),
        token: Some("s3cret".into()),
    })
    .unwrap();
    dash.set_image_encoder(Arc::new(png));
    let url = dash.publish_frame(frame(8, 6, 40));
    assert_eq!(get(dash.local_addr(), &url, None).0, 401);
    assert_eq!(get(dash.local_addr(), &url, Some("wrong")).0, 401);
    assert_eq!(get(dash.local_addr(), &url, Some("s3cret")).0, 200);
    let with_query = format!("{url}&token=s3cret");
    assert_eq!(get(dash.local_addr(), &with_query, None).0, 200);
}
