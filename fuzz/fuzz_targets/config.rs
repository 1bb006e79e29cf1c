//! Tracker configs: parse, split into component tables and check each against its registered
//! kind (fields, types, ranges), as `rotrack check` does. Any outcome but a panic is fine.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    rotrack::link();
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(cfg) = rotrack::pipeline::PipelineConfig::from_str(text, "fuzz.toml") else {
        return;
    };
    let Ok(tables) = cfg.components() else {
        return;
    };
    let factories = rotrack::core::registry::factories();
    for t in tables {
        let kind = t.table.get("kind").and_then(|k| k.as_str()).unwrap_or("");
        if let Some(f) = factories.iter().find(|f| f.role == t.role && f.kind == kind) {
            let mut fields = t.table.clone();
            fields.remove("kind");
            let _ = (f.check)(&fields);
        }
    }
});
