use super::*;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::codes::{CAUSE_CODES, REFUSAL_CODES, REFUSAL_REASONS};

/// Params with every value set, so each row can be filled.
fn full() -> Params {
    Params {
        axis: Some("Fz".into()),
        value: Some(18_000.0),
        limit: Some(120.0),
        min: Some(-18_000.0),
        max: Some(18_000.0),
        unit: Some("N".into()),
        value2: Some(0.5),
        limit2: Some(0.1),
        unit2: Some("deg".into()),
        target: Some(900.0),
        count: Some(3),
        index: Some(4),
        from: Some(900),
        to: Some(3),
        window_ms: Some(1000.0),
        status: Some(0x8002_0000),
        bits: vec![
            "error summary".into(),
            "transducer saturation or A/D error".into(),
        ],
        name: Some("payload".into()),
        other: Some("structure".into()),
        mode: None,
        side: Some("upper".into()),
    }
}

fn cause(code: &str, params: Params) -> Cause {
    Cause::new(code, "THE SERVER'S MESSAGE", params)
}

fn refused<'a>(code: &'a str, reason: Option<&'a str>, params: &'a Params) -> Refusal<'a> {
    Refusal {
        code,
        reason,
        field: Some("force_max_n"),
        params,
        message: "THE SERVER'S MESSAGE",
    }
}

fn has_chinese(s: &str) -> bool {
    s.chars().any(|c| ('\u{4e00}'..='\u{9fff}').contains(&c))
}

#[test]
fn every_cause_code_has_a_sentence_in_both_languages() {
    let p = full();
    for code in CAUSE_CODES {
        let c = cause(code, p.clone());
        let en = text(Lang::En, &c);
        let zh = text(Lang::ZhCn, &c);
        assert!(!en.contains("SERVER"), "{code} has no English sentence");
        assert!(
            !zh.contains("SERVER") && has_chinese(&zh),
            "{code} has no Chinese sentence: {zh}"
        );
        assert!(
            !en.contains("{}") && !zh.contains("{}"),
            "{code}: {en} / {zh}"
        );
    }
}

#[test]
fn every_refusal_code_and_reason_has_a_sentence_in_both_languages() {
    let p = full();
    let server: Vec<&str> = ErrorCode::ALL.iter().map(|c| c.as_str()).collect();
    for code in server.iter().chain(REFUSAL_CODES) {
        for lang in [Lang::En, Lang::ZhCn] {
            let s = refusal(lang, &refused(code, None, &p));
            assert!(!s.contains("SERVER"), "{code} has no sentence in {lang:?}");
        }
        assert!(
            has_chinese(&refusal(Lang::ZhCn, &refused(code, None, &p))),
            "{code}"
        );
    }
    for reason in REFUSAL_REASONS {
        assert!(
            crate::cause_texts::REASONS.iter().any(|r| r.0 == *reason),
            "reason {reason} has no sentence"
        );
        let zh = refusal(Lang::ZhCn, &refused("wrong_mode", Some(reason), &p));
        assert!(has_chinese(&zh) && !zh.contains("SERVER"), "{reason}: {zh}");
    }
}

#[test]
fn every_row_has_as_many_values_as_placeholders_in_both_languages() {
    use crate::cause_texts::{CAUSES, CODES, REASONS};
    for (code, args, en, zh) in CAUSES.iter().chain(REASONS).chain(CODES) {
        assert_eq!(en.matches("{}").count(), args.len(), "{code}: {en}");
        assert_eq!(zh.matches("{}").count(), args.len(), "{code}: {zh}");
    }
}

#[test]
fn a_sensor_overload_names_the_axis_the_value_and_the_range() {
    let p = Params {
        axis: Some("Fz".into()),
        value: Some(-18_000.0),
        min: Some(-18_000.0),
        max: Some(18_000.0),
        unit: Some("N".into()),
        status: Some(0x8002_0000),
        bits: vec![
            "error summary".into(),
            "transducer saturation or A/D error".into(),
        ],
        ..Params::default()
    };
    let c = cause("sensor_overload", p);
    assert_eq!(
        text(Lang::En, &c),
        "sensor overload: Fz at -18000 N, range ±18000 N (status 0x80020000: error summary, \
         transducer saturation or A/D error)"
    );
    let zh = text(Lang::ZhCn, &c);
    assert!(
        zh.starts_with("传感器过载：Fz 为 -18000 N，量程 ±18000 N"),
        "{zh}"
    );
}

#[test]
fn a_requested_stop_says_who_asked_in_both_languages() {
    let mut c = cause("requested", Params::default());
    c.by = Some("sup (supervisor)".into());
    assert_eq!(
        text(Lang::En, &c),
        "a protective stop was requested (by sup (supervisor))"
    );
    let zh = text(Lang::ZhCn, &c);
    assert!(
        zh.starts_with("已请求保护性停止") && zh.contains("sup (supervisor)"),
        "{zh}"
    );
}

#[test]
fn both_languages_are_written_from_the_params() {
    let c = cause("force_limit", Params::over(119.94, 30.0, "N"));
    assert_eq!(
        text(Lang::En, &c),
        "external force 119.94 N above Fmax 30 N"
    );
    assert_eq!(text(Lang::ZhCn, &c), "外力 119.94 N 超过 Fmax 30 N");
}

#[test]
fn a_sequence_end_names_the_sequence_and_the_cause_under_it() {
    let mut c = cause(
        "protective_stop",
        Params {
            mode: Some("hand_guiding".into()),
            ..Params::default()
        },
    );
    c.under = Some(Box::new(cause(
        "force_limit",
        Params::over(130.0, 120.0, "N"),
    )));
    assert_eq!(
        text(Lang::En, &c),
        "hand guiding: ended by a protective stop: external force 130 N above Fmax 120 N"
    );
    assert_eq!(
        text(Lang::ZhCn, &c),
        "手动引导：因保护性停止而结束：外力 130 N 超过 Fmax 120 N"
    );
}

#[test]
fn a_refusal_is_written_by_its_reason_first_in_chinese() {
    let p = Params::default();
    let r = refused("wrong_mode", Some("nothing_latched"), &p);
    assert_eq!(refusal(Lang::ZhCn, &r), "没有锁存的保护性停止或故障");
    assert_eq!(
        refusal(Lang::En, &r),
        "no protective stop or fault is latched"
    );
    let p = Params {
        value: Some(61.0),
        limit: Some(60.0),
        ..Params::default()
    };
    let r = refused("outside_safety_bounds", None, &p);
    assert_eq!(refusal(Lang::ZhCn, &r), "force_max_n = 61 超出安全界限 60");
}

#[test]
fn an_unknown_code_or_a_missing_value_shows_the_message_unchanged() {
    let c = cause("something_new", Params::over(5.0, 1.0, "N"));
    assert_eq!(text(Lang::ZhCn, &c), "THE SERVER'S MESSAGE");
    let c = cause("force_limit", Params::default());
    assert_eq!(text(Lang::ZhCn, &c), "THE SERVER'S MESSAGE");
    let p = Params::default();
    let r = Refusal {
        code: "new_code",
        reason: None,
        field: None,
        params: &p,
        message: "as sent",
    };
    assert_eq!(refusal(Lang::ZhCn, &r), "as sent");
}
