// One runner for every suite. Check forks a child per test; OpenMP stays out of this parent process
// (GCC's OpenMP runtime is not fork-safe once its thread pool exists), so worlds are only ever created
// inside tests.
#include <stdio.h>
#include <stdlib.h>

#include "suites.h"

typedef Suite *suite_fn(void);

static suite_fn *const all_suites[] = {
	kernels_suite,
	grid_suite,
	periodic_suite,
	forces_suite,
	hydrostatic_suite,
	energy_suite,
	dfsph_suite,
	world_suite,
	tension_suite,
	phases_suite,
	coupling_suite,
	host_suite,
	alloc_suite,
	scene_suite,
	io_suite,
	surface_suite,
	fem_suite,
	mesh_suite,
	sources_suite,
	plugin_suite,
	recovery_suite,
	params_suite,
	guards_suite,
	parallel_suite,
	async_suite,
	validation_suite,
};

int main(int argc, char **argv)
{
	// check_hemosph [SUITE [TEST]] runs only that suite (or test); so do CK_RUN_SUITE / CK_RUN_CASE.
	const char *suite = argc > 1 ? argv[1] : NULL;
	const char *test = argc > 2 ? argv[2] : NULL;
	SRunner *runner = srunner_create(all_suites[0]());
	for (size_t i = 1; i < sizeof all_suites / sizeof all_suites[0]; ++i)
		srunner_add_suite(runner, all_suites[i]());
	srunner_run(runner, suite, test, CK_NORMAL);
	int failed = srunner_ntests_failed(runner);
	srunner_free(runner);
	return failed == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
