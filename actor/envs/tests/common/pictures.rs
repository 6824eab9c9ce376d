//! The start pictures a variant's tests draw, check and commit (docs/img/VARIANT/ID.png): the
//! round trip through a PNG file and the committed files, read with devvfs-core's `Picture`.

use devvfs_core::canvas::Canvas;
use devvfs_core::fixtures::Picture;
use std::path::{Path, PathBuf};

/// The project's docs/img/`name` folder, where a variant's pictures are committed.
pub fn docs_img(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/img").join(name)
}

/// `canvas` written as a PNG file and read back: what a viewer of the file sees.
pub fn png_round_trip(canvas: &Canvas, name: &str) -> Picture {
    let file = std::env::temp_dir().join(format!("devvfs-{}-{name}.png", std::process::id()));
    canvas.save_png(&file).unwrap();
    let picture = Picture::read_png(&file);
    std::fs::remove_file(&file).unwrap();
    picture
}

/// Checks each `(id, canvas)` of `pictures` with `check`, as its PNG round trip and as the
/// committed `dir/ID.png` (written by [`write_pictures`]); both must be 8-bit RGB.
pub fn check_pictures(dir: &Path, pictures: Vec<(&'static str, Canvas)>, check: impl Fn(&str, &Picture)) {
    for (id, canvas) in pictures {
        let committed = dir.join(format!("{id}.png"));
        for picture in [png_round_trip(&canvas, id), Picture::read_png(&committed)] {
            assert!(!picture.alpha, "{id}: an RGBA picture, expected RGB");
            check(id, &picture);
        }
    }
}

/// Writes each `(id, canvas)` of `pictures` as `dir/ID.png`.
pub fn write_pictures(dir: &Path, pictures: Vec<(&'static str, Canvas)>) {
    std::fs::create_dir_all(dir).unwrap();
    for (id, canvas) in pictures {
        canvas.save_png(&dir.join(format!("{id}.png"))).unwrap();
    }
}
