// The library's step thread (driver.c): one POSIX thread that runs one job at a time for a world, so
// that a step can run beside the host's frame (include/hemosph/hemosph.h: hsph_world_step_begin). The
// job itself is the step; its parallel loops still go to the world's pool (pool.h) or the host's
// task system, with this thread as their caller.
//
// Everything the starting thread wrote before hsph__driver_start is visible to the job, and
// everything the job wrote is visible to the thread that returns from hsph__driver_wait (a mutex and
// a condition variable hand the job over and back).
#ifndef HSPH_DRIVER_H
#define HSPH_DRIVER_H

typedef struct step_driver step_driver;

typedef void driver_job_fn(void *context);

// A driver with its thread started (it sleeps until the first job). NULL when out of memory or when
// the thread cannot be started. The thread blocks every signal, as the pool's do.
step_driver *hsph__driver_create(void);

// Hand `fn(context)` to the thread and return at once. The previous job must have been waited for.
void hsph__driver_start(step_driver *driver, driver_job_fn *fn, void *context);

// Wait until the job handed over by the last hsph__driver_start has returned (at once if it has, or
// if there is none).
void hsph__driver_wait(step_driver *driver);

// 1 when the calling thread is the driver's own thread (the step's callbacks run there).
int hsph__driver_is_current(const step_driver *driver);

// Whether the driver was created by this process: after fork() its thread exists only in the parent,
// so the child must neither hand it a job nor join it.
int hsph__driver_is_ours(const step_driver *driver);

// Wait for the job, stop and join the thread, free the driver. NULL is a no-op; a driver of another
// process (after fork) is only freed.
void hsph__driver_destroy(step_driver *driver);

#endif
