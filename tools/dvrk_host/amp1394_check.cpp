// amp1394_check: drives a dVRK controller box (the emulated one of `fgds amp`, or a real
// one) through the public dVRK host library (jhu-cisst/mechatronics-software, Amp1394),
// the project's own check program on that library's API. It is compiled by
// tools/dvrk_host_check.sh against a library the user built; no library code is here.
//
//   amp1394_check -pudp:127.0.0.1 [-b6,7] [-n1000] [-r1000] [-j] [-v]
//
// After the library's own ScanNodes (inside PortFactory), for each of its three protocols
// (sequential-read-write, sequential-read-broadcast-write, broadcast-query-read-write):
// power and relay on, amplifiers on, then n cycles at r Hz of ReadAllBoards + a small
// alternating current on the first three axes of the first board + WriteAllBoards, counting
// read and write failures and how far the encoders moved. Then: quadlet read-backs
// (watchdog period, encoder preload), a 100 ms pause without writes that must trip the
// watchdog, and a broadcast power-off that must reach every board. One line per check;
// -j prints one JSON object instead; -v shows the library's own log and each check as it
// completes (on stderr). Exit 0 only if every check passed.
#include "AmpIO.h"
#include "BasePort.h"
#include "PortFactory.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

struct Check {
    std::string name;
    bool ok;
    std::string detail;
};

std::vector<Check> checks;

bool verbose = false;

void record(const std::string &name, bool ok, const std::string &detail) {
    checks.push_back({name, ok, detail});
    if (verbose) std::cerr << (ok ? "PASS " : "FAIL ") << name << ": " << detail << std::endl;
}

bool read_all(BasePort *port, const std::vector<AmpIO *> &boards) {
    bool ok = port->ReadAllBoards();
    for (AmpIO *b : boards) ok = ok && b->ValidRead();
    return ok;
}

// Power, relay and amplifiers on, as sawRobotIO1394 does it (mask/value in the write block).
bool power_up(BasePort *port, const std::vector<AmpIO *> &boards) {
    for (AmpIO *b : boards) {
        b->WriteWatchdogPeriodInSeconds(0.03);
        b->WriteSafetyRelay(true);
        b->WritePowerEnable(true);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(60));   // MV_GOOD + amp delay
    for (int i = 0; i < 5; i++) {
        read_all(port, boards);
        for (AmpIO *b : boards)
            for (unsigned int axis = 0; axis < b->GetNumMotors(); axis++) b->SetAmpEnable(axis, true);
        port->WriteAllBoards();
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    read_all(port, boards);
    bool on = true;
    for (AmpIO *b : boards)
        for (unsigned int axis = 0; axis < b->GetNumMotors(); axis++) on = on && b->GetAmpStatus(axis);
    return on;
}

void run_protocol(BasePort *port, const std::vector<AmpIO *> &boards, BasePort::ProtocolType protocol,
                  const char *name, int cycles, double rate) {
    if (!port->SetProtocol(protocol)) {
        record(std::string("protocol ") + name, false, "SetProtocol refused");
        return;
    }
    bool amps_on = power_up(port, boards);
    AmpIO *first = boards.front();
    int32_t start[3] = {first->GetEncoderPosition(0), first->GetEncoderPosition(1), first->GetEncoderPosition(2)};
    int read_failures = 0, write_failures = 0;
    const auto period = std::chrono::duration<double>(1.0 / rate);
    auto next = Clock::now();
    for (int k = 0; k < cycles; k++) {
        if (!read_all(port, boards)) read_failures++;
        // +-50 mA around each channel's zero, switching every 100 cycles: the joints move.
        uint32_t offset = (k / 100) % 2 ? 0x8000 + 262 : 0x8000 - 262;
        for (AmpIO *b : boards)
            for (unsigned int axis = 0; axis < b->GetNumMotors(); axis++) {
                b->SetAmpEnable(axis, true);
                b->SetMotorCurrent(axis, axis < 3 && b == first ? offset : 0x8000);
            }
        if (!port->WriteAllBoards()) write_failures++;
        next += std::chrono::duration_cast<Clock::duration>(period);
        std::this_thread::sleep_until(next);
    }
    read_all(port, boards);
    int32_t moved = 0;
    for (unsigned int axis = 0; axis < 3; axis++) {
        int32_t d = first->GetEncoderPosition(axis) - start[axis];
        moved += d < 0 ? -d : d;
    }
    std::ostringstream detail;
    detail << cycles << " cycles, read failures " << read_failures << ", write failures "
           << write_failures << ", amps on " << (amps_on ? "yes" : "no") << ", encoders moved "
           << moved << " counts";
    record(std::string("protocol ") + name,
           read_failures == 0 && write_failures == 0 && amps_on && moved > 0, detail.str());
}

}  // namespace

int main(int argc, char **argv) {
    std::string portDescription = "udp:127.0.0.1";
    std::vector<int> ids = {6, 7};
    int cycles = 1000;
    double rate = 1000.0;
    bool json = false;
    for (int i = 1; i < argc; i++) {
        if (strncmp(argv[i], "-p", 2) == 0) portDescription = argv[i] + 2;
        else if (strncmp(argv[i], "-n", 2) == 0) cycles = atoi(argv[i] + 2);
        else if (strncmp(argv[i], "-r", 2) == 0) rate = atof(argv[i] + 2);
        else if (strcmp(argv[i], "-j") == 0) json = true;
        else if (strcmp(argv[i], "-v") == 0) verbose = true;
        else if (strncmp(argv[i], "-b", 2) == 0) {
            ids.clear();
            std::stringstream list(argv[i] + 2);
            std::string item;
            while (std::getline(list, item, ',')) ids.push_back(atoi(item.c_str()));
        } else {
            std::cerr << "usage: amp1394_check [-pPORT] [-bIDS] [-nCYCLES] [-rHZ] [-j] [-v]" << std::endl;
            return 2;
        }
    }
    if (cycles <= 0 || !(rate > 0) || ids.empty()) {
        std::cerr << "amp1394_check: error: need cycles > 0, rate > 0 and at least one board" << std::endl;
        return 2;
    }
    std::ostringstream libraryLog;
    BasePort *port = PortFactory(portDescription.c_str(), verbose ? std::cerr : libraryLog);
    if (!port || !port->IsOK()) {
        std::cerr << "amp1394_check: error: no boards found on " << portDescription << std::endl
                  << libraryLog.str();
        return 1;
    }
    record("scan nodes", port->GetNumOfNodes() >= ids.size(),
           std::to_string(port->GetNumOfNodes()) + " boards found");
    std::vector<AmpIO *> boards;
    for (int id : ids) {
        AmpIO *b = new AmpIO(static_cast<unsigned char>(id));
        port->AddBoard(b);
        boards.push_back(b);
        std::ostringstream d;
        d << "board " << id << ": hardware " << b->GetHardwareVersionString() << ", firmware "
          << b->GetFirmwareVersion();
        record("board " + std::to_string(id), b->GetFirmwareVersion() >= 8, d.str());
    }

    run_protocol(port, boards, BasePort::PROTOCOL_SEQ_RW, "sequential-read-write", cycles, rate);
    run_protocol(port, boards, BasePort::PROTOCOL_SEQ_R_BC_W, "sequential-read-broadcast-write", cycles, rate);
    run_protocol(port, boards, BasePort::PROTOCOL_BC_QRW, "broadcast-query-read-write", cycles, rate);
    port->SetProtocol(BasePort::PROTOCOL_SEQ_RW);

    AmpIO *first = boards.front();
    first->WriteWatchdogPeriod(0x1234);
    int32_t period = first->ReadWatchdogPeriod();
    first->WriteEncoderPreload(3, 12345);
    int32_t preload = 0;
    first->ReadEncoderPreload(3, preload);
    record("quadlet read-back", period == 0x1234 && preload == 12345 + 0x800000,
           "watchdog " + std::to_string(period) + " (wrote 4660), preload " + std::to_string(preload) +
           " (wrote 12345 + 0x800000)");
    first->WriteWatchdogPeriodInSeconds(0.03);

    power_up(port, boards);
    port->WriteAllBoards();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));   // no writes: 30 ms watchdog
    read_all(port, boards);
    bool tripped = true, off = true;
    for (AmpIO *b : boards) {
        tripped = tripped && b->GetWatchdogTimeoutStatus();
        for (unsigned int axis = 0; axis < b->GetNumMotors(); axis++) off = off && !b->GetAmpStatus(axis);
    }
    record("watchdog", tripped && off, std::string("timeout flag ") + (tripped ? "set" : "clear") +
           ", amplifiers " + (off ? "off" : "still on") + " after 100 ms without writes");

    power_up(port, boards);
    AmpIO::WritePowerEnableAll(port, false);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    read_all(port, boards);
    bool unpowered = true;
    for (AmpIO *b : boards) unpowered = unpowered && !b->GetPowerStatus();
    record("broadcast power off", unpowered, unpowered ? "every board unpowered" : "a board kept power");

    bool all = true;
    if (json) std::cout << "{\"checks\": [";
    for (size_t i = 0; i < checks.size(); i++) {
        all = all && checks[i].ok;
        if (json)
            std::cout << (i ? ", " : "") << "{\"name\": \"" << checks[i].name << "\", \"ok\": "
                      << (checks[i].ok ? "true" : "false") << ", \"detail\": \"" << checks[i].detail << "\"}";
        else
            std::cout << (checks[i].ok ? "PASS " : "FAIL ") << checks[i].name << ": " << checks[i].detail << std::endl;
    }
    if (json) std::cout << "], \"passed\": " << (all ? "true" : "false") << "}" << std::endl;
    for (AmpIO *b : boards) {
        port->RemoveBoard(b->GetBoardId());
        delete b;
    }
    delete port;
    return all ? 0 : 1;
}
