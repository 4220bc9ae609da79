use super::*;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn an_output_that_is_an_input_under_another_name_is_refused_naming_both_flags() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("a.csv");
    std::fs::write(&data, "t\n0\n").unwrap();
    let mut o = Outputs::new();
    o.inputs("--data", [&data]);
    let e = o.file("--out", &data).unwrap_err().to_string();
    assert!(
        e.contains("--out") && e.contains("--data") && e.contains("same file"),
        "{e}"
    );
    // Through `..`, a symlink and a hard link: the same file.
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let dotted = sub.join("../a.csv");
    assert!(o.file("--report", &dotted).is_err());
    #[cfg(unix)]
    {
        let link = d.path().join("link.csv");
        std::os::unix::fs::symlink("a.csv", &link).unwrap();
        assert!(o.file("--out", &link).is_err());
        let hard = d.path().join("hard.csv");
        std::fs::hard_link(&data, &hard).unwrap();
        let e = o.file("--checkpoint", &hard).unwrap_err().to_string();
        assert!(e.contains("--checkpoint") && e.contains("--data"), "{e}");
        let e = o.in_place("--checkpoint", &hard).unwrap_err().to_string();
        assert!(e.contains("same file"), "{e}");
    }
    assert_eq!(read(&data), "t\n0\n");
}

#[test]
fn two_outputs_of_one_command_may_not_be_the_same_file() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("x.rvnt");
    let mut o = Outputs::new();
    o.file("--out", &m).unwrap();
    let e = o.file("--report", &m).unwrap_err().to_string();
    assert!(e.contains("--out") && e.contains("--report"), "{e}");
    // A stream takes several.
    #[cfg(unix)]
    {
        o.file("--a", Path::new("/dev/null")).unwrap();
        o.file("--b", Path::new("/dev/null")).unwrap();
    }
    // An output directory and a file inside it under a figure's name.
    let figs = d.path().join("figs");
    let f = o.dir("--plots", &figs).unwrap();
    let r = o.file("--report", &figs.join("fig1.png")).unwrap();
    std::fs::write(o.path(f).join("fig1.png"), b"figure").unwrap();
    o.write(r, b"report").unwrap();
    let e = o.commit().unwrap_err().to_string();
    assert!(e.contains("--plots") && e.contains("--report"), "{e}");
    assert!(!figs.join("fig1.png").exists());
    assert!(!figs.exists(), "the directory made for it is removed again");
}

#[test]
fn nothing_is_in_place_before_the_commit_and_an_abandoned_run_leaves_the_earlier_files() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("m.rvnt");
    let j = d.path().join("m.json");
    std::fs::write(&m, "old model").unwrap();
    std::fs::write(&j, "old json").unwrap();
    {
        let mut o = Outputs::new();
        let om = o.file("--out", &m).unwrap();
        let oj = o.file("--report", &j).unwrap();
        o.write(om, b"new model").unwrap();
        o.write(oj, b"new json").unwrap();
        // Read back where it was written; the user's file is untouched.
        assert_eq!(read(o.path(om)), "new model");
        assert_eq!(o.path(om).file_name(), m.file_name());
        assert_eq!(o.shown(o.path(om)), m);
        assert_eq!(read(&m), "old model");
        // Dropped: a failure or a stop.
    }
    assert_eq!(read(&m), "old model");
    assert_eq!(read(&j), "old json");
    assert_eq!(
        names(d.path()),
        ["m.json", "m.rvnt"],
        "nothing staged is left"
    );
    let mut o = Outputs::new();
    let om = o.file("--out", &m).unwrap();
    let oj = o.file("--report", &j).unwrap();
    o.write(om, b"new model").unwrap();
    o.write(oj, b"new json").unwrap();
    o.commit().unwrap();
    assert_eq!(read(&m), "new model");
    assert_eq!(read(&j), "new json");
    assert_eq!(names(d.path()), ["m.json", "m.rvnt"]);
    assert!(committed());
}

#[test]
fn an_output_not_written_or_discarded_leaves_the_users_file() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("m.rvnt");
    let fig = d.path().join("m_fig.png");
    std::fs::write(&fig, "earlier figure").unwrap();
    let mut o = Outputs::new();
    let om = o.file("--out", &m).unwrap();
    let of = o.file("figure", &fig).unwrap();
    let never = o.file("--report", &d.path().join("r.json")).unwrap();
    o.write(om, b"model").unwrap();
    o.write(of, b"half a figure").unwrap();
    o.discard(of);
    let _ = never;
    o.commit().unwrap();
    assert_eq!(read(&fig), "earlier figure");
    assert_eq!(read(&m), "model");
    assert!(!d.path().join("r.json").exists());
}

#[test]
fn a_directory_output_adds_its_files_beside_the_ones_there() {
    let d = tempfile::tempdir().unwrap();
    let figs = d.path().join("figs");
    std::fs::create_dir_all(figs.join("old")).unwrap();
    std::fs::write(figs.join("mine.txt"), "the user's").unwrap();
    std::fs::write(figs.join("fig1.png"), "earlier").unwrap();
    let mut o = Outputs::new();
    let f = o.dir("--plots", &figs).unwrap();
    let staged = o.path(f).to_path_buf();
    std::fs::write(staged.join("fig1.png"), "new").unwrap();
    std::fs::create_dir_all(staged.join("old")).unwrap();
    std::fs::write(staged.join("old/fig2.png"), "new 2").unwrap();
    std::fs::create_dir_all(staged.join("new_sub")).unwrap();
    std::fs::write(staged.join("new_sub/fig3.png"), "new 3").unwrap();
    assert_eq!(
        o.shown(&staged.join("old/fig2.png")),
        figs.join("old/fig2.png")
    );
    o.commit().unwrap();
    assert_eq!(read(&figs.join("mine.txt")), "the user's");
    assert_eq!(read(&figs.join("fig1.png")), "new");
    assert_eq!(read(&figs.join("old/fig2.png")), "new 2");
    assert_eq!(read(&figs.join("new_sub/fig3.png")), "new 3");
    assert_eq!(names(&figs), ["fig1.png", "mine.txt", "new_sub", "old"]);
}

#[cfg(unix)]
#[test]
fn a_failing_stream_stops_the_commit_before_any_file_is_replaced() {
    let d = tempfile::tempdir().unwrap();
    let m = d.path().join("keep.rvnt");
    std::fs::write(&m, "earlier model").unwrap();
    let mut o = Outputs::new();
    let om = o.file("--out", &m).unwrap();
    let or = o.file("--report", Path::new("/dev/full")).unwrap();
    o.write(om, b"new model").unwrap();
    o.write(or, b"json").unwrap();
    let e = o.commit().unwrap_err().to_string();
    assert!(e.contains("/dev/full"), "{e}");
    assert_eq!(read(&m), "earlier model");
    assert_eq!(names(d.path()), ["keep.rvnt"]);
}

#[cfg(unix)]
#[test]
fn a_symlinked_output_replaces_its_target_and_keeps_the_link() {
    let d = tempfile::tempdir().unwrap();
    let real = d.path().join("real");
    std::fs::create_dir(&real).unwrap();
    std::fs::write(real.join("m.rvnt"), "old").unwrap();
    let link = d.path().join("m.rvnt");
    std::os::unix::fs::symlink("real/m.rvnt", &link).unwrap();
    let mut o = Outputs::new();
    let om = o.file("--out", &link).unwrap();
    assert!(o
        .path(om)
        .starts_with(std::fs::canonicalize(&real).unwrap()));
    o.write(om, b"new").unwrap();
    o.commit().unwrap();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(read(&real.join("m.rvnt")), "new");
    assert_eq!(names(&real), ["m.rvnt"]);
}

#[test]
fn an_output_directory_that_is_a_file_or_missing_parents_are_handled() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("file");
    std::fs::write(&f, "x").unwrap();
    let mut o = Outputs::new();
    let e = o.dir("--plots", &f).unwrap_err().to_string();
    assert!(e.contains("not a directory"), "{e}");
    let e = o
        .file("--out", &d.path().join("no/dir/m.rvnt"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot create a file in"), "{e}");
    let deep = d.path().join("a/b/c");
    let p = o.dir("--plots", &deep).unwrap();
    assert!(deep.is_dir());
    let _ = p;
    drop(o);
    assert!(!d.path().join("a").exists(), "made for nothing: removed");
}
