//! `host-sim report` (issue 35, item 7): the page opens in headless Chromium (Debian's
//! `chromium`, which scripts/test.sh installs) with no console errors, every figure
//! loaded, a screenshot that is not blank, and replay frames that change as time advances;
//! the page is the same bytes on every run. The screenshots are kept as test artifacts in
//! `<target>/report-page/`.
//!
//! A missing Chromium fails the test with what to install (`STAR_CHROMIUM` names another
//! binary).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

mod support;
use support::{host_sim_in_process as host_sim, workspace_root};

/// `<target>/report-page/`: the pages and screenshots, kept after the test.
fn artifacts() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).parent().unwrap().join("report-page");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn chromium() -> PathBuf {
    let path = PathBuf::from(std::env::var("STAR_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into()));
    assert!(
        path.is_file(),
        "{} not found: the report page's browser test needs Debian's chromium (bash scripts/install-cross.sh \
         installs it, or apt-get install chromium; STAR_CHROMIUM=PATH names another binary)",
        path.display()
    );
    path
}

/// Runs headless Chromium on `page` with `args`; returns stdout and stderr.
fn browse(page: &Path, args: &[&str]) -> (String, String) {
    // A profile of its own per run: two browsers on one profile refuse to start.
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let profile = std::env::temp_dir().join(format!("host-sim-chromium-{}-{n}", std::process::id()));
    let out = Command::new(chromium())
        .args([
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1400,900",
            "--virtual-time-budget=6000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.canonicalize().unwrap().display()))
        .output()
        .expect("running chromium");
    let _ = std::fs::remove_dir_all(&profile);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "chromium failed: {stderr}");
    (String::from_utf8_lossy(&out.stdout).into_owned(), stderr)
}

/// The `data-*` attributes of the dumped page's `<body>`.
fn body_data(dom: &str) -> BTreeMap<String, String> {
    let start = dom.find("<body").expect("a <body> in the dumped DOM");
    let tag = &dom[start..start + dom[start..].find('>').unwrap()];
    tag.split(" data-")
        .skip(1)
        .filter_map(|attr| {
            let (key, value) = attr.split_once("=\"")?;
            Some((key.to_string(), value.split('"').next()?.to_string()))
        })
        .collect()
}

/// Fails on what the page or the browser reported as an error.
fn no_console_errors(data: &BTreeMap<String, String>, stderr: &str) {
    assert_eq!(data.get("errors").map(String::as_str), Some("0"), "errors caught on the page: {data:?}");
    let bad: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("Uncaught") || (l.contains("CONSOLE") && l.to_lowercase().contains("error")))
        .collect();
    assert!(bad.is_empty(), "console errors: {bad:#?}");
}

/// The screenshot is not blank: many colours, and most pixels are not the background's.
fn not_blank(png_path: &Path) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png_path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(channels).map(|p| &p[..3]).collect();
    let mut counts: BTreeMap<&[u8], usize> = BTreeMap::new();
    for p in &pixels {
        *counts.entry(p).or_default() += 1;
    }
    let most = counts.values().max().copied().unwrap_or(0);
    assert!(counts.len() > 200, "{}: only {} colours", png_path.display(), counts.len());
    assert!(most * 10 < pixels.len() * 9, "{}: 90% of the pixels are one colour", png_path.display());
}

/// Opens `page` twice (the DOM after 6 s of virtual time, and a screenshot `shot`) and checks
/// it; returns the body's data attributes.
fn check_in_browser(page: &Path, shot: &Path) -> BTreeMap<String, String> {
    let (dom, stderr) = browse(page, &["--dump-dom"]);
    let data = body_data(&dom);
    assert_eq!(
        data.get("ready").map(String::as_str),
        Some("1"),
        "the replay never got ready: {data:?}\n{stderr}"
    );
    no_console_errors(&data, &stderr);
    assert_eq!(data.get("figures"), data.get("figures-loaded"), "every figure loads: {data:?}");
    for (key, what) in [("frame0", "pixels"), ("base0", "trunk position")] {
        let later = key.replace('0', "1");
        let (a, b) = (&data[key], &data[&later]);
        let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
        assert_eq!(a.len(), 2, "two views: {data:?}");
        for view in 0..2 {
            assert_ne!(
                a[view], b[view],
                "view {view}: the {what} at t = 0 and t = 1 s are the same: {data:?}"
            );
        }
    }
    let _ = std::fs::remove_file(shot);
    let (_, stderr) = browse(page, &[&format!("--screenshot={}", shot.display())]);
    assert!(!stderr.contains("Uncaught"), "{stderr}");
    not_blank(shot);
    println!("screenshot: {}", shot.display());
    data
}

#[test]
fn the_shipped_victims_page_opens_with_its_figures_and_a_moving_replay() {
    let dir = artifacts().join("anymal");
    let _ = std::fs::remove_dir_all(&dir);
    let args = ["report", "--robot", "anymal", "--out", dir.to_str().unwrap(), "--control-steps", "200"];
    let printed = host_sim(&args).unwrap_or_else(|e| panic!("{e:#}"));
    let page = dir.join("report.html");
    let first = std::fs::read(&page).unwrap();
    assert!(printed.contains("report.html"), "{printed}");
    host_sim(&args).unwrap();
    assert!(first == std::fs::read(&page).unwrap(), "the page is the same bytes on every run");
    let text = String::from_utf8(first).unwrap();
    for part in
        ["Attack tables", "STAR study", "MCU timing", "check verdict", "Beside the paper", "WebGLRenderer"]
    {
        assert!(text.contains(part), "the page has {part}");
    }
    assert!(!text.contains("src=\"http") && !text.contains("href=\"http"), "nothing is fetched at view time");
    let data = check_in_browser(&page, &artifacts().join("anymal.png"));
    let shipped_pngs = ["heatmap.png", "motion.png", "motion_fall.png", "sweep.png", "certify.png"]
        .iter()
        .filter(|f| workspace_root().join("results/anymal").join(f).is_file())
        .count();
    assert_eq!(data["figures"], shipped_pngs.to_string(), "every figure of results/anymal is on the page");
    println!("page: {} ({} bytes)", page.display(), text.len());
}

#[test]
fn a_users_policy_gets_its_page_beside_it_with_what_is_missing_named() {
    let dir = artifacts().join("user");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let image = support::import_legged_gym(&dir);
    let args = ["report", "--robot", "anymal", "--victim", image.to_str().unwrap(), "--control-steps", "150"];
    host_sim(&args).unwrap_or_else(|e| panic!("{e:#}"));
    let page = dir.join("legged_gym-results/anymal/report.html");
    let text = std::fs::read_to_string(&page).unwrap();
    assert!(text.contains("falls back to PGD-10"), "no table: PGD-10, and the page says so");
    assert!(text.contains("host-sim eval --robot anymal --victim"), "the missing table names its command");
    assert!(text.contains("draw the shipped victims only"), "the shipped-only figures are named");
    let data = check_in_browser(&page, &artifacts().join("user.png"));
    assert_eq!(data["figures"], "0");
}

#[test]
fn a_missing_policy_is_a_clear_error() {
    let e = host_sim(&["report", "--robot", "anymal", "--victim", "/nonexistent/p.img", "--out", "/tmp/x"])
        .unwrap_err();
    assert!(format!("{e:#}").contains("/nonexistent/p.img"), "{e:#}");
}
