// amp1394_loop: the real dVRK host library (jhu-cisst/mechatronics-software, Amp1394) doing
// the exchange of the project's controller adapter -- read the boards, command every axis,
// write the boards -- at a fixed rate for a fixed time, timed. It is the reference side of
// tools/bench_deployment.py; tools/dvrk_host_check.sh shows how it is compiled against a
// library the user built. No library code is here.
//
//   amp1394_loop -pudp:127.0.0.1 [-b6,7] [-r1500] [-t60] [-Psrw|srbw|bqrw] [-wUS] [-sNS] [-S]
//
// -S: wait for the next deadline by polling the clock instead of sleeping, as fgds adapter
// --idle spin does (the library's own receive still blocks in select()).
//
// -sNS: the process's Linux timer slack (prctl PR_SET_TIMERSLACK), as fgds adapter
// --timer-slack-ns sets its own; without it the kernel's default (50 us) applies.
//
// -wUS: busy work of US microseconds between the read and the write, a stand-in for the
// computation of a controller (the loop itself computes nothing: it writes zero current),
// to see how the overruns depend on the time left in the period.
//
// Prints one JSON object: cycles, overruns (cycles whose write ended after the next
// deadline), read and write failures, percentiles in us of the exchange time
// (ReadAllBoards + WriteAllBoards, without the -w work) and of the wake-up lateness (a
// cycle's start after its deadline), and feedback losses: runs of failed reads lasting
// 20 ms or more, the adapter's (and the dVRK's) feedback timeout. Exit 0 if it ran, 1 if
// no board was found.
#include "AmpIO.h"
#include "BasePort.h"
#include "PortFactory.h"

#include <sys/prctl.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using Clock = std::chrono::steady_clock;

static double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    size_t i = static_cast<size_t>(p / 100.0 * (v.size() - 1) + 0.5);
    return v[std::min(i, v.size() - 1)];
}

int main(int argc, char **argv) {
    std::string portDescription = "udp:127.0.0.1", protocol = "srw";
    std::vector<int> ids = {6, 7};
    double rate = 1500.0, seconds = 60.0, work_us = 0.0;
    long slack_ns = 0;
    bool spin = false;
    for (int i = 1; i < argc; i++) {
        if (strncmp(argv[i], "-p", 2) == 0) portDescription = argv[i] + 2;
        else if (strncmp(argv[i], "-r", 2) == 0) rate = atof(argv[i] + 2);
        else if (strncmp(argv[i], "-t", 2) == 0) seconds = atof(argv[i] + 2);
        else if (strncmp(argv[i], "-P", 2) == 0) protocol = argv[i] + 2;
        else if (strncmp(argv[i], "-w", 2) == 0) work_us = atof(argv[i] + 2);
        else if (strncmp(argv[i], "-s", 2) == 0) slack_ns = atol(argv[i] + 2);
        else if (strcmp(argv[i], "-S") == 0) spin = true;
        else if (strncmp(argv[i], "-b", 2) == 0) {
            ids.clear();
            std::stringstream list(argv[i] + 2);
            std::string item;
            while (std::getline(list, item, ',')) ids.push_back(atoi(item.c_str()));
        } else {
            std::cerr << "usage: amp1394_loop [-pPORT] [-bIDS] [-rHZ] [-tSECONDS] [-Psrw|srbw|bqrw] [-wUS] [-sNS] [-S]" << std::endl;
            return 2;
        }
    }
    BasePort::ProtocolType prot;
    if (protocol == "srw") prot = BasePort::PROTOCOL_SEQ_RW;
    else if (protocol == "srbw") prot = BasePort::PROTOCOL_SEQ_R_BC_W;
    else if (protocol == "bqrw") prot = BasePort::PROTOCOL_BC_QRW;
    else { std::cerr << "amp1394_loop: error: unknown protocol " << protocol << std::endl; return 2; }
    if (!(rate > 0) || !(seconds > 0) || !(work_us >= 0) || ids.empty()) {
        std::cerr << "amp1394_loop: error: need rate > 0, seconds > 0, work >= 0 and a board" << std::endl;
        return 2;
    }
    if (slack_ns < 0 || (slack_ns > 0 && prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(slack_ns)) != 0)) {
        std::cerr << "amp1394_loop: error: timer slack " << slack_ns << " ns refused" << std::endl;
        return 2;
    }
    std::ostringstream log;
    BasePort *port = PortFactory(portDescription.c_str(), log);
    if (!port || !port->IsOK()) {
        std::cerr << "amp1394_loop: error: no boards found on " << portDescription << std::endl;
        return 1;
    }
    std::vector<AmpIO *> boards;
    for (int id : ids) {
        AmpIO *b = new AmpIO(static_cast<unsigned char>(id));
        port->AddBoard(b);
        boards.push_back(b);
    }
    port->SetProtocol(prot);
    for (AmpIO *b : boards) {
        b->WriteWatchdogPeriodInSeconds(0.03);
        b->WriteSafetyRelay(true);
        b->WritePowerEnable(true);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(60));

    const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate));
    std::vector<double> exchange_us, wake_us;   // wake: start of a cycle after its deadline
    exchange_us.reserve(static_cast<size_t>(seconds * rate));
    wake_us.reserve(static_cast<size_t>(seconds * rate));
    long overruns = 0, read_failures = 0, write_failures = 0, losses = 0;
    Clock::time_point failing_since{};
    bool failing = false, counted = false;
    auto deadline = Clock::now(), next = deadline + period;
    const auto stop = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    while (Clock::now() < stop) {   // wall-clock time, as the adapter runs
        auto start = Clock::now();
        wake_us.push_back(std::chrono::duration<double, std::micro>(start - deadline).count());
        bool read_ok = port->ReadAllBoards();
        for (AmpIO *b : boards) read_ok = read_ok && b->ValidRead();
        Clock::duration worked{};
        if (work_us > 0) {
            const auto began = Clock::now();
            const auto done = began + std::chrono::duration_cast<Clock::duration>(
                std::chrono::duration<double, std::micro>(work_us));
            while (Clock::now() < done) {}
            worked = Clock::now() - began;
        }
        for (AmpIO *b : boards)
            for (unsigned int axis = 0; axis < b->GetNumMotors(); axis++) {
                b->SetAmpEnable(axis, true);
                b->SetMotorCurrent(axis, 0x8000);
            }
        if (!port->WriteAllBoards()) write_failures++;
        auto end = Clock::now();
        exchange_us.push_back(std::chrono::duration<double, std::micro>(end - start - worked).count());
        if (!read_ok) {
            read_failures++;
            if (!failing) { failing = true; counted = false; failing_since = start; }
            if (!counted && end - failing_since >= std::chrono::milliseconds(20)) { losses++; counted = true; }
        } else {
            failing = false;
        }
        if (end > next) {
            overruns++;
            while (next < end) next += period;   // skip missed deadlines, as the adapter does
        }
        if (spin)
            while (Clock::now() < next) {}
        else
            std::this_thread::sleep_until(next);
        deadline = next;
        next += period;
    }
    AmpIO::WritePowerEnableAll(port, false);
    std::cout << "{\"library\": \"Amp1394\", \"protocol\": \"" << protocol << "\", \"rate_hz\": " << rate
              << ", \"work_us\": " << work_us << ", \"timer_slack_ns\": " << prctl(PR_GET_TIMERSLACK)
              << ", \"idle\": \"" << (spin ? "spin" : "sleep") << "\""
              << ", \"cycles\": " << exchange_us.size() << ", \"overruns\": " << overruns
              << ", \"overrun_percent\": " << 100.0 * overruns / std::max<size_t>(exchange_us.size(), 1)
              << ", \"read_failures\": " << read_failures << ", \"write_failures\": " << write_failures
              << ", \"feedback_losses\": " << losses
              << ", \"exchange_us\": {\"p50\": " << percentile(exchange_us, 50)
              << ", \"p99\": " << percentile(exchange_us, 99) << ", \"max\": " << percentile(exchange_us, 100)
              << "}, \"wake_us\": {\"p50\": " << percentile(wake_us, 50)
              << ", \"p99\": " << percentile(wake_us, 99) << "}}" << std::endl;
    for (AmpIO *b : boards) {
        port->RemoveBoard(b->GetBoardId());
        delete b;
    }
    delete port;
    return 0;
}
