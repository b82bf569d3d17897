#![no_main]
//! Any bytes into `servoease follow`'s JSON-lines parser (the host tool's
//! `follow/input.rs`, compiled in here on its own: it is a leaf that needs
//! only serde_json, and the whole tool would build for minutes): no
//! panic; an accepted line has finite numbers, known axes, a `t` of 0 or
//! more, velocities only where it gives positions, and written back as
//! JSON it parses to itself.
use libfuzzer_sys::fuzz_target;

#[allow(dead_code, unreachable_pub)]
#[path = "../../../host-cli/src/follow/input.rs"]
mod input;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let axes = ["pan".to_string(), "tilt".to_string()];
    let Ok(line) = input::parse_line(text, &axes) else {
        return;
    };
    let all = line.to.iter().chain(&line.velocity);
    for &(k, x) in all {
        assert!(k < axes.len() && x.is_finite());
    }
    assert!(line.t.is_none_or(|t| t.is_finite() && t >= 0.0));
    for (k, _) in &line.velocity {
        assert!(line.to.iter().any(|(j, _)| j == k));
    }
    let obj = |v: &[(usize, f64)]| {
        let m: serde_json::Map<String, serde_json::Value> = v
            .iter()
            .map(|&(k, x)| (axes[k].clone(), serde_json::json!(x)))
            .collect();
        serde_json::Value::Object(m)
    };
    let mut back = serde_json::json!({ "to": obj(&line.to) });
    if !line.velocity.is_empty() {
        back["velocity"] = obj(&line.velocity);
    }
    if let Some(t) = line.t {
        back["t"] = serde_json::json!(t);
    }
    let again = input::parse_line(&back.to_string(), &axes).expect("its own JSON");
    assert_eq!(again.t, line.t);
    let sorted = |v: &[(usize, f64)]| {
        let mut v = v.to_vec();
        v.sort_by_key(|x| x.0);
        v
    };
    // A key given twice keeps the last value (serde_json's map): compare
    // by axis.
    let dedup = |v: &[(usize, f64)]| {
        let mut out: Vec<(usize, f64)> = Vec::new();
        for &(k, x) in v {
            match out.iter_mut().find(|(j, _)| *j == k) {
                Some(e) => e.1 = x,
                None => out.push((k, x)),
            }
        }
        sorted(&out)
    };
    assert_eq!(sorted(&again.to), dedup(&line.to));
    assert_eq!(sorted(&again.velocity), dedup(&line.velocity));
});
