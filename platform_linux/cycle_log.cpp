#include "cycle_log.hpp"

#include <cerrno>
#include <chrono>
#include <cstring>

namespace camtrack::platform {

bool CycleLog::open(const std::string& path, std::string& error) {
    file_ = std::fopen(path.c_str(), "w");
    if (!file_) {
        error = "cannot create " + path + ": " + std::strerror(errno);
        return false;
    }
    stop_.store(false);
    std::fprintf(file_, "cycle,t,state,fault,flags,step_ns,cycle_ns");
    for (int i = 1; i <= kJoints; ++i) std::fprintf(file_, ",q_cmd%d", i);
    for (int i = 1; i <= kJoints; ++i) std::fprintf(file_, ",dq%d", i);
    for (int i = 1; i <= kJoints; ++i) std::fprintf(file_, ",q_fb%d", i);
    std::fprintf(file_, ",p_x,p_y,p_z,v_x,v_y,v_z\n");
    thread_ = std::thread([this] { run(); });
    return true;
}

void CycleLog::drain() {
    CycleRecord r;
    while (ring_.pop(r)) {
        std::fprintf(file_, "%llu,%.6f,%d,%d,%u,%u,%u", static_cast<unsigned long long>(r.cycle),
                     static_cast<double>(r.t_ns) * 1e-9, static_cast<int>(r.state), static_cast<int>(r.fault),
                     static_cast<unsigned>(r.flags), r.step_ns, r.cycle_ns);
        for (int i = 0; i < kJoints; ++i) std::fprintf(file_, ",%.7f", r.q_cmd[i]);
        for (int i = 0; i < kJoints; ++i) std::fprintf(file_, ",%.7f", r.dq[i]);
        for (int i = 0; i < kJoints; ++i) std::fprintf(file_, ",%.7f", r.q_fb[i]);
        std::fprintf(file_, ",%.6f,%.6f,%.6f,%.5f,%.5f,%.5f\n", r.p_est.x(), r.p_est.y(), r.p_est.z(), r.v_est.x(),
                     r.v_est.y(), r.v_est.z());
        written_.fetch_add(1, std::memory_order_relaxed);
    }
}

void CycleLog::run() {
    while (!stop_.load()) {
        drain();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    drain();
}

void CycleLog::close() {
    if (!file_) return;
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    if (dropped_.load() > 0)
        std::fprintf(file_, "# %llu records dropped (ring full)\n", static_cast<unsigned long long>(dropped_.load()));
    std::fclose(file_);
    file_ = nullptr;
}

}  // namespace camtrack::platform
