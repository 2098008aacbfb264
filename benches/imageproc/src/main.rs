//! imageproc's Canny (its own Gaussian σ 1.4 included) on the red channel of every PNG in a
//! directory, grouped by the size prefix of the file names the vision benchmark writes
//! (`176x143_00.png` …; the 88×72 group is the 176×143 frames averaged 2×2). Prints one JSON
//! object: size → median µs per frame.

use std::collections::BTreeMap;
use std::time::Instant;

fn main() {
    let dir = std::env::args().nth(1).expect("usage: imageproc-canny-timing DIR");
    let mut groups: BTreeMap<String, Vec<image::GrayImage>> = BTreeMap::new();
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .expect("frame directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    paths.sort();
    for p in paths {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let size = name.split('_').next().unwrap_or("").to_owned();
        let rgb = image::open(&p).expect("frame").to_rgb8();
        let red = image::GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
            image::Luma([rgb.get_pixel(x, y)[0]])
        });
        if size == "176x143" {
            let (w, h) = (88, 72);
            let half = image::GrayImage::from_fn(w, h, |x, y| {
                let px = |dx: u32, dy: u32| {
                    red.get_pixel((2 * x + dx).min(175), (2 * y + dy).min(142))[0] as u32
                };
                image::Luma([((px(0, 0) + px(1, 0) + px(0, 1) + px(1, 1) + 2) / 4) as u8])
            });
            groups.entry("88x72".into()).or_default().push(half);
        }
        groups.entry(size).or_default().push(red);
    }
    let mut out = Vec::new();
    for (size, frames) in &groups {
        let reps = if frames[0].width() < 200 { 200 } else { 20 };
        let mut times: Vec<f64> = frames
            .iter()
            .map(|f| {
                let start = Instant::now();
                for _ in 0..reps {
                    std::hint::black_box(imageproc::edges::canny(f, 50.0, 120.0));
                }
                start.elapsed().as_secs_f64() * 1e6 / reps as f64
            })
            .collect();
        times.sort_by(f64::total_cmp);
        out.push(format!("\"{size}\": {:.3}", times[times.len() / 2]));
    }
    println!("{{{}}}", out.join(", "));
}
