// fgds_dvrk_driver: a headless driver for the UNMODIFIED dVRK console in text mode.
//
// The console (jhu-dvrk/sawIntuitiveResearchKit, sawIntuitiveResearchKitSystem -t) has no
// keyboard commands in text mode but 'q'. It loads components from shared libraries named
// in a cisst component-manager file (its option -m), so this one is loaded into it:
//
//   sawIntuitiveResearchKitSystem -t -j system.json -m manager.json
//
// with manager.json (tools/dvrk_console_check.sh writes it):
//   {"components": [{"shared-library": "/path/libfgds_dvrk_driver.so",
//                    "class-name": "fgds_dvrk_driver",
//                    "constructor-arg": {"Name": "fgds_driver", "Period": 0.01}}],
//    "connections": [
//      {"required": {"component": "fgds_driver", "interface": "Main"},
//       "provided": {"component": "system", "interface": "Main"}},
//      {"required": {"component": "fgds_driver", "interface": "Arm"},
//       "provided": {"component": "PSM1", "interface": "Arm"}},
//      {"required": {"component": "fgds_driver", "interface": "IO"},
//       "provided": {"component": "IO1", "interface": "Configuration"}}]}
//
// It prints every error, warning and status message of the console, every state of the arm
// connected to "Arm" (named FGDS_DRIVER_ARM in the output, default PSM1) and what the
// system reports of it (SYSTEM_ARM_STATE: ENABLED once enabled and homed, or FAULT),
// calls system/Main "home" (which powers the arms on first) FGDS_DRIVER_HOME_AFTER seconds
// after start (default 2), and every FGDS_DRIVER_REPORT seconds (default 1) the period
// statistics of the IO component and of the arm, and the arm's measured joint positions.
// With FGDS_DRIVER_MOVE_AFTER set (s), that long after the arm reports HOMED it sends the
// arm a move_jp to its measured position plus FGDS_DRIVER_MOVE (comma-separated offsets of
// the first joints, rad or m; default 0.2,0.1,0.02), and from then on each report prints
// the largest distance of those joints to the goal (MOVE_ERROR).
// Every line starts with "fgds-driver [t]", t in s since the console started.
//
// Build it against a built console (cisst and sawIntuitiveResearchKit headers and
// libraries; no other dependency), for example with cisst installed in $P:
//   g++ -std=c++17 -O2 -shared -fPIC -o libfgds_dvrk_driver.so fgds_dvrk_driver.cpp \
//       -I$P/include $(pkg-config --cflags jsoncpp) -L$P/lib -lcisstMultiTask -lcisstParameterTypes -lcisstVector \
//       -lcisstOSAbstraction -lcisstCommon
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>

#include <cisstMultiTask/mtsInterfaceRequired.h>
#include <cisstMultiTask/mtsIntervalStatistics.h>
#include <cisstMultiTask/mtsManagerLocal.h>
#include <cisstMultiTask/mtsTaskPeriodic.h>
#include <cisstParameterTypes/prmKeyValue.h>
#include <cisstParameterTypes/prmPositionJointSet.h>
#include <cisstParameterTypes/prmStateJoint.h>

#include <vector>

class fgds_dvrk_driver: public mtsTaskPeriodic
{
    CMN_DECLARE_SERVICES(CMN_DYNAMIC_CREATION_ONEARG, CMN_LOG_ALLOW_DEFAULT);

public:
    explicit fgds_dvrk_driver(const mtsTaskPeriodicConstructorArg & arg):
        mtsTaskPeriodic(arg) { Init(); }
    fgds_dvrk_driver(const std::string & name, double period):
        mtsTaskPeriodic(name, period) { Init(); }
    ~fgds_dvrk_driver() override {}

    void Configure(const std::string & = "") override {}
    void Startup(void) override { m_start = Now(); }
    void Run(void) override;
    void Cleanup(void) override { Report(); }

private:
    struct {
        mtsFunctionVoid home;
    } m_main;
    struct {
        mtsFunctionRead period_statistics, measured_js;
        mtsFunctionWrite move_jp;
    } m_arm;
    struct {
        mtsFunctionRead period_statistics, period_statistics_read, period_statistics_write;
    } m_io;
    double m_start = 0.0, m_home_after = 2.0, m_report = 1.0, m_last_report = 0.0;
    bool m_home_sent = false;
    std::string m_arm_name = "PSM1";
    double m_move_after = -1.0, m_homed_at = -1.0;   // s; < 0: no move / not homed yet
    std::vector<double> m_move_offsets{0.2, 0.1, 0.02}, m_goal;
    bool m_move_sent = false;

    static double Env(const char * name, double fallback) {
        const char * value = std::getenv(name);
        return value ? std::atof(value) : fallback;
    }
    static double Now(void) {
        return mtsManagerLocal::GetInstance()->GetTimeServer().GetRelativeTime();
    }
    void Print(const std::string & what, const std::string & text) {
        std::ostringstream line;
        char stamp[32];
        std::snprintf(stamp, sizeof stamp, "[%.3f]", Now());
        // one line per message: multi-line messages keep their lines, indented
        std::string flat = text;
        for (std::string::size_type p = 0; (p = flat.find('\n', p)) != std::string::npos; p += 2) {
            flat.replace(p, 1, "\n  ");
        }
        line << "fgds-driver " << stamp << " " << what << ": " << flat << "\n";
        std::cout << line.str() << std::flush;
    }
    void Init(void);
    void OnError(const mtsMessage & m) { Print("ERROR", m.Message); }
    void OnWarning(const mtsMessage & m) { Print("WARNING", m.Message); }
    void OnStatus(const mtsMessage & m) { Print("STATUS", m.Message); }
    void OnSystemArmState(const prmKeyValue & kv) {
        Print("SYSTEM_ARM_STATE", kv.Key + " " + (kv.Value.empty() ? "-" : kv.Value));
    }
    void OnArmState(const std::string & state) {
        Print("ARM_STATE", m_arm_name + " " + state);
        if (state == "HOMED" && m_homed_at < 0.0) m_homed_at = Now() - m_start;
    }
    void Move(void);
    void OnArmDesiredState(const std::string & state) {
        Print("ARM_DESIRED_STATE", m_arm_name + " " + state);
    }
    void Timing(const char * who, mtsFunctionRead & read);
    void Report(void);
};

CMN_DECLARE_SERVICES_INSTANTIATION(fgds_dvrk_driver);
CMN_IMPLEMENT_SERVICES_DERIVED_ONEARG(fgds_dvrk_driver, mtsTaskPeriodic, mtsTaskPeriodicConstructorArg)

void fgds_dvrk_driver::Init(void)
{
    m_home_after = Env("FGDS_DRIVER_HOME_AFTER", 2.0);
    m_report = Env("FGDS_DRIVER_REPORT", 1.0);
    m_move_after = Env("FGDS_DRIVER_MOVE_AFTER", -1.0);
    if (const char * offsets = std::getenv("FGDS_DRIVER_MOVE")) {
        m_move_offsets.clear();
        std::stringstream list(offsets);
        std::string item;
        while (std::getline(list, item, ',')) m_move_offsets.push_back(std::atof(item.c_str()));
    }
    if (const char * arm_name = std::getenv("FGDS_DRIVER_ARM")) {
        m_arm_name = arm_name;
    }
    mtsInterfaceRequired * main = AddInterfaceRequired("Main");
    main->AddFunction("home", m_main.home);
    main->AddEventHandlerWrite(&fgds_dvrk_driver::OnError, this, "error");
    main->AddEventHandlerWrite(&fgds_dvrk_driver::OnWarning, this, "warning");
    main->AddEventHandlerWrite(&fgds_dvrk_driver::OnStatus, this, "status");
    main->AddEventHandlerWrite(&fgds_dvrk_driver::OnSystemArmState, this, "arm_current_state");
    mtsInterfaceRequired * arm = AddInterfaceRequired("Arm", MTS_OPTIONAL);
    arm->AddFunction("period_statistics", m_arm.period_statistics);
    arm->AddFunction("measured_js", m_arm.measured_js);
    arm->AddFunction("move_jp", m_arm.move_jp);
    arm->AddEventHandlerWrite(&fgds_dvrk_driver::OnArmState, this, "current_state");
    arm->AddEventHandlerWrite(&fgds_dvrk_driver::OnArmDesiredState, this, "desired_state");
    mtsInterfaceRequired * io = AddInterfaceRequired("IO", MTS_OPTIONAL);
    io->AddFunction("period_statistics", m_io.period_statistics);
    io->AddFunction("period_statistics_read", m_io.period_statistics_read);
    io->AddFunction("period_statistics_write", m_io.period_statistics_write);
}

void fgds_dvrk_driver::Run(void)
{
    ProcessQueuedCommands();
    ProcessQueuedEvents();
    const double t = Now() - m_start;
    if (!m_home_sent && t >= m_home_after) {
        m_home_sent = true;
        Print("INFO", "calling system/Main home (power on, then home every arm)");
        m_main.home();
    }
    if (!m_move_sent && m_move_after >= 0.0 && m_homed_at >= 0.0 && t >= m_homed_at + m_move_after) {
        m_move_sent = true;
        Move();
    }
    if (m_report > 0.0 && t - m_last_report >= m_report) {
        m_last_report = t;
        Report();
    }
}

void fgds_dvrk_driver::Move(void)
{
    prmStateJoint js;
    if (!m_arm.measured_js.IsValid() || !m_arm.measured_js(js).IsOK() || !m_arm.move_jp.IsValid()) {
        Print("ERROR", "move_jp: the arm's measured_js or move_jp is not available");
        return;
    }
    prmPositionJointSet goal;
    goal.Goal().SetSize(js.Position().size());
    m_goal.assign(js.Position().begin(), js.Position().end());
    std::ostringstream text;
    text << "move_jp goal";
    for (size_t i = 0; i < m_goal.size(); ++i) {
        if (i < m_move_offsets.size()) m_goal[i] += m_move_offsets[i];
        goal.Goal()[i] = m_goal[i];
        text << " " << m_goal[i];
    }
    Print("MOVE", text.str());
    m_arm.move_jp(goal);
}

void fgds_dvrk_driver::Timing(const char * who, mtsFunctionRead & read)
{
    mtsIntervalStatistics stats;
    if (!read.IsValid() || !read(stats).IsOK()) {
        return;
    }
    char text[256];
    std::snprintf(text, sizeof text,
                  "%s period avg %.3f ms std %.3f ms min %.3f ms max %.3f ms compute avg %.3f ms "
                  "overruns %u samples %u",
                  who, 1e3 * stats.PeriodAvg(), 1e3 * stats.PeriodStdDev(), 1e3 * stats.PeriodMin(),
                  1e3 * stats.PeriodMax(), 1e3 * stats.ComputeTimeAvg(), stats.NumberOfOverruns(),
                  stats.NumberOfSamples());
    Print("TIMING", text);
}

void fgds_dvrk_driver::Report(void)
{
    Timing("IO", m_io.period_statistics);
    Timing("IO-read", m_io.period_statistics_read);
    Timing("IO-write", m_io.period_statistics_write);
    Timing("arm", m_arm.period_statistics);
    prmStateJoint js;
    if (m_arm.measured_js.IsValid() && m_arm.measured_js(js).IsOK()) {
        std::ostringstream q;
        q << "valid " << js.Valid() << " position";
        for (size_t i = 0; i < js.Position().size(); ++i) {
            q << " " << js.Position()[i];
        }
        Print("JOINTS", q.str());
        if (m_move_sent && !m_goal.empty()) {
            double worst = 0.0;
            for (size_t i = 0; i < m_move_offsets.size() && i < js.Position().size(); ++i) {
                const double e = std::abs(js.Position()[i] - m_goal[i]);
                worst = e > worst ? e : worst;
            }
            char text[96];
            std::snprintf(text, sizeof text, "largest distance of the moved joints to the goal %.5f",
                          worst);
            Print("MOVE_ERROR", text);
        }
    }
}
