// The trainer of trainer_host.c as a C++ host would write it: RAII ownership of the world, a
// std::thread for the 1 kHz haptics loop with a std::atomic stop flag, the host's tissue sheet in
// std::vector. A capsule instrument (a probe) is drawn across the pool along a straight line.
// The hemosph headers are plain C with extern "C": nothing to wrap. `make check` builds and runs it;
// `trainer_host_cpp [FRAMES]`.
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <thread>
#include <vector>

#include <hemosph/hemosph.h>
#include <hemosph/host.h>

namespace {

struct world_deleter {
	void operator()(hsph_world *w) const { hsph_world_destroy(w); }
};
using world_ptr = std::unique_ptr<hsph_world, world_deleter>;

bool ok(hsph_world *w, hsph_result r, const char *what)
{
	if (r != HSPH_OK)
		std::fprintf(stderr, "trainer (C++): %s: %s: %s\n", what, hsph_result_string(r), hsph_world_last_error(w));
	return r == HSPH_OK;
}

const int frames = 24;       // 0.4 s of 60 Hz frames, unless the command line asks otherwise
const int sheet_n = 9;       // vertices per side of the host's tissue sheet

} // namespace

int main(int argc, char **argv)
{
	const int frame_count = argc > 1 && std::atoi(argv[1]) > 0 ? std::atoi(argv[1]) : frames;
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.004f;
	def.num_threads = 1; // leave the other cores to the haptics and render threads
	for (float &m : def.domain_max)
		m = 0.08f;
	hsph_world *raw = nullptr;
	char error[256];
	if (hsph_world_create(&def, &raw, error, sizeof error) != HSPH_OK) {
		std::fprintf(stderr, "trainer (C++): %s\n", error);
		return 1;
	}
	world_ptr world(raw);

	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	block.min[0] = 0.015f, block.min[1] = 0.012f, block.min[2] = 0.015f; // m
	block.max[0] = 0.065f, block.max[1] = 0.032f, block.max[2] = 0.065f;
	size_t particles = 0;
	if (!ok(raw, hsph_world_add_block(raw, &block, &particles), "add_block"))
		return 1;

	std::vector<float> rest, now, vel;
	std::vector<uint32_t> tris;
	for (int j = 0; j < sheet_n; ++j)
		for (int i = 0; i < sheet_n; ++i) {
			rest.insert(rest.end(), { 0.005f + 0.07f * i / (sheet_n - 1), 0.008f, 0.005f + 0.07f * j / (sheet_n - 1) });
			if (i + 1 < sheet_n && j + 1 < sheet_n) {
				uint32_t a = uint32_t(j * sheet_n + i), b = a + 1, c = a + sheet_n, d = c + 1;
				tris.insert(tris.end(), { a, c, b, b, c, d });
			}
		}
	now = rest;
	vel.assign(rest.size(), 0.0f);
	hsph_host_surface_id sheet = { 0, 0 };
	if (!ok(raw, hsph_world_add_host_surface(raw, rest.size() / 3, rest.data(), tris.size() / 3, tris.data(), &sheet),
	        "add_host_surface"))
		return 1;

	hsph_tool_def probe;
	hsph_tool_def_init(&probe, sizeof probe);
	probe.shape = HSPH_TOOL_CAPSULE;
	probe.radius = 0.003f;
	probe.half_length = 0.01f; // along its local x: here the world's z (see the orientation below)
	probe.position[0] = 0.02f, probe.position[1] = 0.05f, probe.position[2] = 0.04f;
	const float s = std::sqrt(0.5f);
	const float yaw[4] = { 0.0f, s, 0.0f, s }; // 90 degrees about y: local x becomes -z
	for (int a = 0; a < 4; ++a)
		probe.orientation[a] = yaw[a];
	hsph_tool_id tool = { 0, 0 };
	if (!ok(raw, hsph_world_add_tool(raw, &probe, &tool), "add_tool"))
		return 1;

	// The haptics loop: the only call from this thread is hsph_tool_get_feedback (lock-free reads).
	std::atomic<bool> running(true);
	long reads = 0;
	double peak = 0.0;
	const hsph_world *reader_world = raw;
	std::thread haptics([&] {
		auto next = std::chrono::steady_clock::now();
		while (running.load(std::memory_order_relaxed)) {
			hsph_tool_feedback f;
			if (hsph_tool_get_feedback(reader_world, tool, &f, sizeof f) == HSPH_OK) {
				peak = std::fmax(peak, std::sqrt(f.force[0] * f.force[0] + f.force[1] * f.force[1] + f.force[2] * f.force[2]));
				++reads;
			}
			next += std::chrono::milliseconds(1); // absolute deadlines keep the mean at 1 kHz
			std::this_thread::sleep_until(next);
		}
	});

	const double frame = 1.0 / 60.0;
	const float spring = 2e4f, damping = 300.0f, vertex_mass = 5e-3f; // the host's firm tissue (see the C host)
	const auto started = std::chrono::steady_clock::now();
	uint32_t steps = 0;
	int done = 0;
	bool good = true;
	for (; done < frame_count && good; ++done) {
		// Down into the pool over 10 frames, then drawn across it in +x at 0.1 m/s.
		double t = (done + 1) * frame;
		bool lowering = t < 10 * frame;
		float pos[3] = { float(0.02 + (lowering ? 0.0 : 0.1 * (t - 10 * frame))),
		                 float(0.05 - 0.024 * (lowering ? t / (10 * frame) : 1.0)), 0.04f };
		float v[3] = { lowering ? 0.0f : 0.1f, lowering ? float(-0.024 / (10 * frame)) : 0.0f, 0.0f };
		good = ok(raw, hsph_tool_set_pose(raw, tool, pos, yaw, v, nullptr), "tool_set_pose");
		uint32_t taken = 0;
		good = good && ok(raw, hsph_world_advance(raw, frame, 100000, &taken), "advance");
		steps += taken;
		const float *force = nullptr;
		size_t count = 0;
		good = good && ok(raw, hsph_host_surface_forces(raw, sheet, &force, &count), "host_surface_forces");
		for (size_t k = 0; good && k < 3 * count; ++k) {
			const float dt = float(frame); // implicit Euler of the host's spring model
			vel[k] = (vel[k] + dt * (force[k] / vertex_mass - spring * (now[k] - rest[k]))) /
			         (1.0f + dt * damping + dt * dt * spring);
			now[k] += dt * vel[k];
		}
		good = good && ok(raw, hsph_host_surface_update(raw, sheet, now.data(), vel.data()), "host_surface_update");
	}
	const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
	running = false;
	haptics.join();

	double dent = 0.0; // deepest dent of the sheet, m
	for (size_t k = 1; k < now.size(); k += 3)
		dent = std::fmax(dent, rest[k] - now[k]);
	std::printf("trainer (C++): %d frames of 1/60 s, %u steps, %zu particles, %.2f s of wall time\n", done, steps,
	            particles, wall);
	std::printf("trainer (C++): haptics read %ld times (%.0f Hz), peak probe force %.3g N; deepest dent of the host's "
	            "tissue %.3g mm\n",
	            reads, reads / wall, peak, 1e3 * dent);
	return good ? 0 : 1;
}
