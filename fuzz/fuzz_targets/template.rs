//! Template JSON on arbitrary text: a template or a `TemplateError`, and a template that loads
//! comes back identical from its own JSON (`from_json(to_json())` is documented as exact).
#![no_main]

use fidmark_core::Template;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(template) = Template::from_json(text) {
        let again = Template::from_json(&template.to_json()).expect("a template's own JSON loads");
        assert_eq!(again, template);
    }
});
