//! Fuzzes the NMODL parser: any bytes must give a module or diagnostics, never a panic or a hang; a
//! module that parses must print to text that parses back to the same module.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew::nmodl::parse::{ParseOptions, parse};
use sinew::nmodl::print::print;
use sinew::nmodl::source::SourceMap;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let mut sources = SourceMap::new();
    // A path in a folder that does not exist, so INCLUDE never reads real files.
    let file = sources.add("/nonexistent/fuzz.mod", text.as_ref());
    if let Ok(module) = parse(&mut sources, file, &ParseOptions::default()) {
        let printed = print(&module);
        let mut again = SourceMap::new();
        let file = again.add("/nonexistent/printed.mod", printed.as_str());
        match parse(&mut again, file, &ParseOptions::default()) {
            Ok(m) => assert!(m == module, "print → parse changed the module:\n{printed}"),
            Err(d) => panic!("printed module does not parse: {d:?}\n{printed}"),
        }
    }
});
