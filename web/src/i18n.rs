//! Every string the HMI shows, in English and Simplified Chinese, from one table.
//!
//! The table is the `texts!` invocation below: one line per key, English first, then zh-CN. The
//! panels never write literal text; they call [`tr`] with the current [`Lang`], so switching
//! the language re-renders every label from here. Strings with values use `{}` placeholders,
//! filled in order by [`tr_args`]. Units are always mm, deg, N and N·m.

/// A display language.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lang {
    /// English.
    #[default]
    En,
    /// Simplified Chinese.
    ZhCn,
}

impl Lang {
    /// The BCP 47 tag, used for `<html lang>` and stored in the browser.
    pub fn tag(self) -> &'static str {
        match self {
            Lang::En => "en",
            Lang::ZhCn => "zh-CN",
        }
    }

    /// Parses a tag written by [`Lang::tag`]; unknown tags give `None`.
    pub fn from_tag(tag: &str) -> Option<Lang> {
        match tag {
            "en" => Some(Lang::En),
            "zh-CN" => Some(Lang::ZhCn),
            _ => None,
        }
    }

    /// The other language (the toggle button).
    pub fn other(self) -> Lang {
        match self {
            Lang::En => Lang::ZhCn,
            Lang::ZhCn => Lang::En,
        }
    }
}

macro_rules! texts {
    ($($key:ident => $en:expr, $zh:expr;)*) => {
        /// A key of the string table.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum T { $(#[allow(missing_docs)] $key,)* }

        impl T {
            /// Every key, for the completeness test.
            pub const ALL: &'static [T] = &[$(T::$key,)*];

            /// The key's name, as written in `data-t` attributes of `static/index.html`.
            pub fn name(self) -> &'static str {
                match self { $(T::$key => stringify!($key),)* }
            }

            /// The key named `name`, if there is one.
            pub fn from_name(name: &str) -> Option<T> {
                match name { $(stringify!($key) => Some(T::$key),)* _ => None }
            }

            fn text(self, lang: Lang) -> &'static str {
                match (self, lang) {
                    $((T::$key, Lang::En) => $en, (T::$key, Lang::ZhCn) => $zh,)*
                }
            }
        }
    };
}

texts! {
    AppTitle => "Featherlift", "Featherlift 力随装配";
    LangToggle => "中文", "English";
    Connection => "Link", "连接";
    Connected => "connected", "已连接";
    Connecting => "connecting…", "连接中…";
    Disconnected => "NO LINK", "连接断开";
    CellMode => "Mode", "模式";
    Lease => "Control", "控制权";
    LeaseFree => "free", "空闲";
    LeaseYou => "you ({})", "您（{}）";
    Faults => "Faults", "故障";
    FaultsNone => "none", "无";
    StopCause => "Stop", "停止原因";
    StopButton => "STOP", "停止";
    StopButtonSub => "protective stop", "保护性停止";
    StopSent => "Protective stop sent", "已发送保护性停止";
    StopFailed => "STOP NOT CONFIRMED: {}", "停止未确认：{}";
    SignInTitle => "Sign in", "登录";
    UserName => "User", "用户名";
    Password => "Password", "密码";
    SignIn => "Sign in", "登录";
    SignOut => "Sign out", "退出";
    SignInFailed => "Sign-in refused: {}", "登录被拒绝：{}";
    RoleOperator => "operator", "操作员";
    RoleSupervisor => "supervisor", "监督员";
    RoleEngineer => "engineer", "工程师";
    SupervisorBanner => "Supervisor view: read only. Only the protective stop acts on the cell.", "监督视图：只读。仅保护性停止可作用于设备。";
    TakeLease => "Take control", "获取控制权";
    ReleaseLease => "Release control", "释放控制权";
    TcpPose => "Tool pose", "工具位姿";
    Joints => "Joints", "关节";
    NoReading => "—", "—";
    WrenchTitle => "External wrench (tool frame), last {} s", "外力/力矩（工具坐标系），最近 {} 秒";
    StepCalibration => "1  Calibrate", "1  标定";
    StepGuiding => "2  Hand guiding", "2  手动引导";
    StepUnload => "3  Gravity unload", "3  重力卸载";
    StepSettings => "Settings", "设置";
    StepEvents => "Events", "事件";
    Preconditions => "Before you start", "开始前检查";
    Met => "OK", "满足";
    NotMet => "NOT MET", "不满足";
    NextAction => "Next: {}", "下一步：{}";
    Progress => "Progress", "进度";
    CalStageOffset => "Sensor offset (nothing mounted)", "传感器零点（未安装负载）";
    CalStageFixture => "Fixture", "工装";
    CalStagePayload => "Fixture + part", "工装 + 零件";
    CalPlannedPoses => "Planned poses: {}", "计划位姿：{} 个";
    CalPoseDone => "pose {} of {}", "位姿 {} / {}";
    CalMonitor => "Collision monitor: {} N now, {} N peak, stops above {} N", "碰撞监测：当前 {} N，峰值 {} N，超过 {} N 即停止";
    HoldToRun => "HOLD TO RUN", "按住运行";
    HoldToRunHint => "Hold the button (or the space bar). Releasing stops the arm.", "按住按钮（或空格键）。松开即停止。";
    Running => "RUNNING", "运行中";
    Released => "released: stopped", "已松开：已停止";
    FitTitle => "Fit of the {} stage", "{}阶段拟合结果";
    FitR => "Correlation R", "相关系数 R";
    FitSigma => "Std. deviation σ", "标准差 σ";
    FitMass => "Mass", "质量";
    FitCom => "Centre of mass (tool frame)", "质心（工具坐标系）";
    FitCond => "Condition number", "条件数";
    FitResiduals => "Residual per pose", "各位姿残差";
    VerdictPass => "PASS: R ≥ {} and σ ≤ {}", "合格：R ≥ {} 且 σ ≤ {}";
    VerdictFail => "FAIL: {}", "不合格：{}";
    Accept => "Accept", "接受";
    PoseCount => "Poses to visit (fixture and part stages)", "标定位姿数（工装和零件阶段）";
    MountedLoads => "Mounted", "已安装";
    PartLabel => "Part", "零件";
    Declare => "Declare", "确认安装";
    NoneMounted => "none", "无";
    PreStageLoads => "Declared loads match the stage: {}", "已声明负载与阶段相符：{}";
    PreFixtureFirst => "Fixture calibrated first", "已先完成工装标定";
    PreFixtureFirstWhy => "the fixture is declared: accept a fixture fit first, or declare the part alone to fit both together", "已声明工装：请先接受工装拟合，或仅声明零件以一起拟合";
    EngineerDecides => "An engineer accepts or rejects the fit (sign in as engineer at this or another station).", "由工程师接受或拒绝拟合结果（在本工位或其他工位以工程师身份登录）。";
    Redo => "Redo", "重做";
    VerifyTitle => "Verification: live residual", "验证：实时残差";
    VerifyStart => "Verify at rest", "静止验证";
    Retare => "Re-tare at rest", "静止时重新调零";
    DemoAccounts => "Simulation accounts: {}", "仿真账户：{}";
    VerifyHint => "Move the part by hand guiding; the residual must stay below Fmin.", "手动引导移动零件，残差须保持在 Fmin 以下。";
    CalAccepted => "Calibration accepted", "标定已接受";
    GuideMode => "Mode", "模式";
    ModeFree => "Free", "自由";
    ModeTranslation => "Translate only", "仅平移";
    ModeRotation => "Rotate only", "仅旋转";
    ModeAxisLocks => "Axis locks", "轴锁定";
    ModeInsertion => "Insertion axis", "插入轴";
    SpeedScale => "Speed", "速度";
    HoldToEnable => "HOLD TO GUIDE", "按住引导";
    Guiding => "GUIDING", "引导中";
    SCurveTitle => "Follow law: speed vs force", "跟随律：速度-力曲线";
    LimitTripped => "LIMIT TRIPPED: {}", "超限停止：{}";
    StopRequestedTrip => "STOP REQUESTED: {}", "已请求停止：{}";
    SensorFaultTrip => "SENSOR FAULT: {}", "传感器故障：{}";
    FaultTrip => "FAULT: {}", "故障：{}";
    StopTrip => "PROTECTIVE STOP: {}", "保护性停止：{}";
    ReArmHint => "Let go of the part, check the path is clear, then re-arm.", "松开零件，确认路径无障碍后重新使能。";
    ReArm => "RE-ARM", "重新使能";
    Fastened => "The part is fastened to the structure (I checked it)", "零件已紧固到结构上（本人已确认）";
    GuideStop => "End guiding", "结束引导";
    GuideStopHint => "Ends hand guiding with the arm at rest (needed before the unload).", "在机械臂静止时结束手动引导（卸载前需要）。";
    PreNotGuidingWhy => "end hand guiding first (step 2: End guiding)", "请先结束手动引导（第 2 步：结束引导）";
    HoldToUnload => "HOLD TO UNLOAD", "按住卸载";
    HoldToRestore => "HOLD TO RESTORE SUPPORT", "按住恢复支撑";
    Unloading => "UNLOADING", "卸载中";
    HoldToUnloadHint => "The first press starts the ramp. It runs only while you hold the button (or the space bar); releasing holds the ramp and the arm where they are.", "首次按下即开始卸载。仅在按住按钮（或空格键）时运行；松开则卸载与机械臂停在原处。";
    Pause => "Pause", "暂停";
    Resume => "Resume", "继续";
    Abort => "Abort", "中止";
    SupportForce => "Support force", "支撑力";
    SupportTarget => "target {}", "目标 {}";
    UnloadDone => "Unload complete", "卸载完成";
    CompletionRecord => "Completion record", "完成记录";
    SettingsHint => "Engineer only. The server checks every value.", "仅限工程师。服务器会校验每个数值。";
    Save => "Save", "保存";
    Saved => "Saved", "已保存";
    SettingsSum => "Settings", "设置";
    SetProposed => "Proposed by {} (checksum {}): applies once a second engineer, or an engineer at a cell station, confirms it", "由 {} 提议（校验和 {}）：第二位工程师或在单元工位的工程师确认后生效";
    Confirm => "Confirm", "确认";
    Withdraw => "Withdraw", "撤回";
    Fmin => "Fmin (dead band)", "Fmin（死区）";
    Fmax => "Fmax (stop)", "Fmax（停止）";
    Mmin => "Mmin (dead band)", "Mmin（死区）";
    Mmax => "Mmax (stop)", "Mmax（停止）";
    VirtualHand => "Virtual hand (simulation)", "虚拟手（仿真）";
    VirtualHandHint => "Hold a pad, or drag on the part in the 3D view (near an edge to twist it).", "按住方向键，或在三维视图中拖动零件（靠近边缘拖动可扭转）。";
    UnloadDuration => "Ramp time, s", "卸载时间（秒）";
    PushForce => "Push", "推力";
    SimActs => "The technician at the cell (simulation)", "现场技术员操作（仿真）";
    SimPayloadRemove => "Take the part off", "取下零件";
    SimPayloadClamp => "Clamp the part on", "夹紧零件";
    SimFasten => "Fasten the part", "紧固零件";
    SimClampsOpen => "Open the clamps", "松开夹具";
    CurrentStep => "Current step", "当前步骤";
    Operator => "Operator", "操作者";
    RecentEvents => "Recent events", "最近事件";
    SetForceMin => "Fmin: force dead band", "Fmin：力死区";
    SetForceMax => "Fmax: force stop limit", "Fmax：力停止限值";
    SetTorqueMin => "Mmin: torque dead band", "Mmin：力矩死区";
    SetTorqueMax => "Mmax: torque stop limit", "Mmax：力矩停止限值";
    SetSigmaK => "k: fit σ ≤ k·Fmin", "k：拟合 σ ≤ k·Fmin";
    SetMinR => "Smallest accepted R", "最小接受 R";
    SetLinearSpeed => "Speed at Fmax", "Fmax 时速度";
    SetAngularSpeed => "Turn rate at Mmax", "Mmax 时角速度";
    SetFilter => "Hand-force filter cutoff", "手力滤波截止频率";
    SignInHint => "Operators and engineers at the station; supervisors anywhere (read only).", "操作员和工程师在工位登录；监督员可远程登录（只读）。";
    ModeDisconnected => "no robot", "无机器人数据";
    ModeIdle => "idle", "待机";
    ModeCalibrating => "calibrating", "标定中";
    ModeVerifying => "verifying", "验证中";
    ModeHandGuiding => "hand guiding", "手动引导";
    ModeUnloading => "unloading", "卸载中";
    ModeProtectiveStop => "PROTECTIVE STOP", "保护性停止";
    ModeFault => "FAULT", "故障";
    Simulation => "simulation", "仿真";
    PreLease => "You hold control", "您持有控制权";
    PreLeaseOther => "held by {}: ask them to release it", "由 {} 持有：请其释放";
    PreLeaseNobody => "nobody holds it: press Take control", "无人持有：请点击获取控制权";
    PreNoLatch => "No protective stop or fault latched", "无保护性停止或故障锁定";
    PreLinks => "Robot and sensor data are fresh", "机器人与传感器数据正常";
    PreLinksWhy => "robot {}, sensor {}", "机器人 {}，传感器 {}";
    Fresh => "fresh", "正常";
    Stale => "STALE", "中断";
    PreCalValid => "Calibration valid for the mounted loads", "标定对当前负载有效";
    PreCalValidWhy => "no accepted calibration matches the mounted fixture and part: run step 1", "无与当前工装和零件匹配的已接受标定：请执行第 1 步";
    PreResidual => "Residual at rest below Fmin", "静止残差低于 Fmin";
    PreResidualWhy => "residual {} (Fmin {})", "残差 {}（Fmin {}）";
    PreResidualUnknown => "not measured yet: run the verification", "尚未测量：请执行验证";
    PreStandstill => "Arm at standstill", "机械臂静止";
    PreMounted => "Mounted: {}", "已安装：{}";
    PreMountedNothing => "nothing", "无";
    PreFastened => "Part fastened to the structure, confirmed by the operator", "零件已紧固到结构，操作员已确认";
    PreFastenedWhy => "tick the box below after checking every fastener", "检查所有紧固件后勾选下方确认框";
    PrePayloadCal => "Payload calibrated (its weight is what is handed over)", "零件已标定（卸载量为其重量）";
    PreNotGuiding => "Not guiding or calibrating", "未处于引导或标定中";
    NextTakeLease => "take control (top bar)", "获取控制权（顶部栏）";
    NextResolveStop => "clear the cause, then RE-ARM", "排除原因后重新使能";
    NextRunStage => "hold HOLD TO RUN until all poses are done: the arm visits each pose slowly, then parks; releasing stops it", "按住“按住运行”直到全部位姿完成：机械臂缓慢到达各位姿后停到停放位；松开即停止";
    LeaseLost => "control lost: the server received no heartbeat in time", "控制权丢失：服务器未及时收到心跳";
    NextMountPart => "fixture done: clamp the part on, declare it (Part), then run the part stage", "夹具已完成：夹紧零件并声明（零件），然后运行零件阶段";
    NextDecide => "check the fit, then Accept or Redo", "检查拟合结果，然后接受或重做";
    NextVerify => "guide the part a little; watch the residual", "稍微引导零件，观察残差";
    NextGuide => "hold HOLD TO GUIDE (or the space bar) and move the part", "按住“按住引导”（或空格键）移动零件";
    NextFasten => "fasten the part, then confirm it below", "紧固零件后在下方确认";
    NextStartUnload => "hold HOLD TO UNLOAD and watch the support force", "按住“按住卸载”并观察支撑力";
    NextUnloadRunning => "keep holding while the support force follows its target", "保持按住，观察支撑力跟随目标";
    NextUnloadDone => "unload complete: open the clamps, declare the fixture alone (step 1), then guide the arm clear of the part (step 2)", "卸载完成：松开夹具，只声明工装（第 1 步），然后引导机械臂离开零件（第 2 步）";
    NextGuideToFace => "choose Translate only and hold a pad: the arm follows your push; bring every hole over its pin (readout below)", "选择“仅平移”并按住方向键：机械臂跟随推力；使每个孔对准其定位销（见下方读数）";
    NextInsert => "the holes are over the pins: in Translate only, push gently along the face normal onto them (the pins' lead-ins centre the holes; the arm slows as the gap closes)", "孔已对准定位销：在“仅平移”模式下沿安装面法向轻推到位（定位销导向锥使孔对中；间隙越小机械臂越慢）";
    NextSeatedEnd => "seated on the pins: let go, End guiding, then fasten the part (step 3)", "已落座在定位销上：松手，结束引导，然后紧固零件（第 3 步）";
    NextGuideClear => "the part is on the structure: guide the arm away from it (+Z) until the fixture is clear", "零件已在结构上：引导机械臂离开零件（+Z），直到工装脱离";
    NextReleaseDone => "the arm is clear of the part: the part is fastened on the structure, the job is done", "机械臂已离开零件：零件已紧固在结构上，作业完成";
    NextRemoveFixture => "take the part and the fixture off, declare nothing mounted, then hold HOLD TO RUN (the arm stays still while the sensor offset is read)", "取下零件和工装，声明未安装负载，然后按住“按住运行”（读取传感器零点时机械臂不动）";
    NextMountFixture => "offset done: mount the fixture, declare it (Fixture), then run the fixture stage (the arm visits each pose, then parks)", "零点已完成：安装工装并声明（工装），然后运行工装阶段（机械臂依次到达各位姿后停到停放位）";
    SimFixtureRemove => "Take the fixture off", "取下工装";
    SimFixtureMount => "Mount the fixture", "安装工装";
    SeatTitle => "To the seated pose", "距落座位姿";
    SeatMove => "move X {} Y {} Z {} · distance {} · turn {}", "移动 X {} Y {} Z {} · 距离 {} · 转角 {}";
    SeatGap => "part's face {} above the mounting face", "零件面高于安装面 {}";
    SeatPin => "pin {}: {} across, {} above the tip", "定位销 {}：横向 {}，高于销尖 {}";
    SeatSeated => "seated on the pins", "已落座在定位销上";
    SeatSlowed => "near the structure: at most {} mm/s", "靠近结构：最快 {} mm/s";
    SeatClearance => "fixture {} from the part (clear from {})", "工装距零件 {}（{} 起视为脱离）";
    SeatClear => "arm clear of the part", "机械臂已离开零件";
    NextCalDone => "calibration done: go to step 2", "标定完成：进入第 2 步";
    NextCalFix => "fix what is NOT MET above", "处理上方“不满足”的项目";
    StopByHmi => "Protective stop from the HMI", "来自 HMI 的保护性停止";
    WeightHandedOver => "Weight handed over", "已移交重量";
    Duration => "Duration", "时长";
    FinalSupport => "Final support force", "最终支撑力";
    AssemblyId => "Assembly record", "装配记录";
    LinkLost => "Connection to the cell lost: the arm stops by itself. Reconnecting…", "与设备的连接已断开：机械臂会自动停止。正在重连…";
    CauseBy => "{} (by {})", "{}（由 {} 请求）";
    CauseJoin => "{}: {}", "{}：{}";
    PreLeaseHolder => "An operator holds control", "有操作员持有控制权";
    PreLeaseHolderWho => "{} is operating", "{} 正在操作";
    PreLeaseHolderNobody => "nobody is operating", "无人操作";
    Error => "Error: {}", "错误：{}";
    Refused => "Refused: {}", "被拒绝：{}";
    SetAllowed => "allowed: over {} up to {}", "允许：大于 {}，至多 {}";
    SetAllowedBelow => "allowed: over {} and under {}", "允许：大于 {}，小于 {}";
    SetPaper => "default: {}", "默认：{}";
    SetAbovePaper => "above the default ({})", "高于默认值（{}）";
    SetBelowPaper => "below the default ({})", "低于默认值（{}）";
    SetNotANumber => "“{}” is not a number: type digits and a point, e.g. 12.5", "“{}”不是数字：请输入数字和小数点，例如 12.5";
    SetOutOfRange => "{} is outside the allowed range ({})", "{} 超出允许范围（{}）";
    SetNotAbove => "must be more than {} ({})", "必须大于 {}（{}）";
    SetNotAboveHysteresis => "must be more than the dead band's hysteresis ({})", "必须大于死区滞环（{}）";
    SetNotSaved => "Not saved: correct the fields marked in red", "未保存：请更正标红的字段";
}

/// The text of `key` in `lang`.
pub fn tr(lang: Lang, key: T) -> &'static str {
    key.text(lang)
}

/// The text of `key` in `lang` with its `{}` placeholders filled by `args`, in order. Missing
/// arguments leave the placeholder empty; extra ones are ignored.
pub fn tr_args(lang: Lang, key: T, args: &[&str]) -> String {
    let mut out = String::new();
    let mut rest = tr(lang, key);
    let mut args = args.iter();
    while let Some(at) = rest.find("{}") {
        out.push_str(&rest[..at]);
        if let Some(arg) = args.next() {
            out.push_str(arg);
        }
        rest = &rest[at + 2..];
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placeholders(s: &str) -> usize {
        s.matches("{}").count()
    }

    #[test]
    fn every_key_has_both_languages_with_the_same_placeholders() {
        for &key in T::ALL {
            let en = tr(Lang::En, key);
            let zh = tr(Lang::ZhCn, key);
            assert!(
                !en.is_empty() && !zh.is_empty(),
                "{key:?} has an empty text"
            );
            assert_eq!(placeholders(en), placeholders(zh), "{key:?}: {en} / {zh}");
        }
    }

    #[test]
    fn chinese_differs_from_english_where_it_is_words() {
        let same: Vec<_> = T::ALL
            .iter()
            .filter(|&&k| tr(Lang::En, k) == tr(Lang::ZhCn, k) && k != T::NoReading)
            .collect();
        assert!(same.is_empty(), "untranslated: {same:?}");
    }

    #[test]
    fn placeholders_fill_in_order() {
        assert_eq!(
            tr_args(Lang::En, T::CalPoseDone, &["3", "8"]),
            "pose 3 of 8"
        );
        assert_eq!(
            tr_args(Lang::ZhCn, T::CalPoseDone, &["3", "8"]),
            "位姿 3 / 8"
        );
        assert_eq!(tr_args(Lang::En, T::CalPoseDone, &["3"]), "pose 3 of ");
    }

    #[test]
    fn every_data_t_in_the_page_is_a_key() {
        let page = include_str!("../../static/index.html");
        let mut count = 0;
        for chunk in page.split("data-t=\"").skip(1) {
            let name = chunk.split('"').next().unwrap_or_default();
            assert!(
                T::from_name(name).is_some(),
                "index.html uses unknown key {name:?}"
            );
            count += 1;
        }
        assert!(count > 40, "only {count} labels found");
        for &key in T::ALL {
            assert_eq!(T::from_name(key.name()), Some(key));
        }
    }

    /// The page's shell shows each `data-t` element's English text before the wasm runs.
    #[test]
    fn the_page_carries_each_labels_english_text() {
        let page = include_str!("../../static/index.html");
        for chunk in page.split("data-t=\"").skip(1) {
            let name = chunk.split('"').next().unwrap_or_default();
            let Some(key) = T::from_name(name) else {
                continue;
            };
            let inline = chunk
                .split_once('>')
                .and_then(|(_, rest)| rest.split_once('<'))
                .map(|(text, _)| text)
                .unwrap_or_default();
            let english = tr(Lang::En, key)
                .replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;");
            assert_eq!(inline, english, "index.html's text of {name}");
        }
    }

    #[test]
    fn tags_round_trip() {
        for lang in [Lang::En, Lang::ZhCn] {
            assert_eq!(Lang::from_tag(lang.tag()), Some(lang));
            assert_eq!(lang.other().other(), lang);
        }
        assert_eq!(Lang::from_tag("fr"), None);
    }
}
