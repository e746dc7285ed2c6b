// Every Check suite of the test runner, one per module (tests mirror src/).
#ifndef HSPH_TEST_SUITES_H
#define HSPH_TEST_SUITES_H

#include <check.h>

Suite *kernels_suite(void);
Suite *grid_suite(void);
Suite *periodic_suite(void);
Suite *forces_suite(void);
Suite *hydrostatic_suite(void);
Suite *energy_suite(void);
Suite *dfsph_suite(void);
Suite *world_suite(void);
Suite *tension_suite(void);
Suite *phases_suite(void);
Suite *coupling_suite(void);
Suite *host_suite(void);
Suite *alloc_suite(void);
Suite *scene_suite(void);
Suite *io_suite(void);
Suite *surface_suite(void);
Suite *fem_suite(void);
Suite *mesh_suite(void);
Suite *sources_suite(void);
Suite *plugin_suite(void);
Suite *recovery_suite(void);
Suite *params_suite(void);
Suite *guards_suite(void);
Suite *parallel_suite(void);
Suite *async_suite(void);
Suite *validation_suite(void);

#endif
