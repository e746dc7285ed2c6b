// The library's step thread (driver.h). C99 + POSIX threads.
#define _POSIX_C_SOURCE 200809L

#include "base/driver.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include "base/alloc.h"

struct step_driver {
	pthread_mutex_t lock;  // guards every field below but `thread` and `owner`
	pthread_cond_t wake;   // a job was handed over, or stop
	pthread_cond_t idle;   // the job returned
	driver_job_fn *fn;
	void *context;
	int pending;           // a job was handed over and has not returned
	int stop;
	pthread_t thread;
	pid_t owner;
};

static void *driver_thread(void *arg)
{
	step_driver *d = arg;
	pthread_mutex_lock(&d->lock);
	for (;;) {
		while (!d->pending && !d->stop)
			pthread_cond_wait(&d->wake, &d->lock);
		if (!d->pending)
			break; // stop, with no job left
		driver_job_fn *fn = d->fn;
		void *context = d->context;
		// The job runs without the lock: the host may meanwhile call hsph__driver_wait (and sleep).
		pthread_mutex_unlock(&d->lock);
		fn(context);
		pthread_mutex_lock(&d->lock);
		d->pending = 0;
		pthread_cond_broadcast(&d->idle);
	}
	pthread_mutex_unlock(&d->lock);
	return NULL;
}

step_driver *hsph__driver_create(void)
{
	step_driver *d = hsph__mem_calloc(1, sizeof *d);
	if (d == NULL)
		return NULL;
	if (pthread_mutex_init(&d->lock, NULL) != 0) {
		hsph__mem_free(d);
		return NULL;
	}
	int wake_ok = pthread_cond_init(&d->wake, NULL) == 0;
	int idle_ok = wake_ok && pthread_cond_init(&d->idle, NULL) == 0;
	// The thread blocks every signal: a host's handlers run on the host's own threads.
	sigset_t all, old;
	sigfillset(&all);
	pthread_sigmask(SIG_SETMASK, &all, &old);
	int started = idle_ok && pthread_create(&d->thread, NULL, driver_thread, d) == 0;
	pthread_sigmask(SIG_SETMASK, &old, NULL);
	if (!started) {
		if (idle_ok)
			pthread_cond_destroy(&d->idle);
		if (wake_ok)
			pthread_cond_destroy(&d->wake);
		pthread_mutex_destroy(&d->lock);
		hsph__mem_free(d);
		return NULL;
	}
	d->owner = getpid();
	return d;
}

void hsph__driver_start(step_driver *d, driver_job_fn *fn, void *context)
{
	pthread_mutex_lock(&d->lock);
	d->fn = fn;
	d->context = context;
	d->pending = 1;
	pthread_cond_signal(&d->wake);
	pthread_mutex_unlock(&d->lock);
}

void hsph__driver_wait(step_driver *d)
{
	pthread_mutex_lock(&d->lock);
	while (d->pending)
		pthread_cond_wait(&d->idle, &d->lock);
	pthread_mutex_unlock(&d->lock);
}

int hsph__driver_is_current(const step_driver *d)
{
	return d != NULL && d->owner == getpid() && pthread_equal(d->thread, pthread_self());
}

int hsph__driver_is_ours(const step_driver *d)
{
	return d->owner == getpid();
}

void hsph__driver_destroy(step_driver *d)
{
	if (d == NULL)
		return;
	if (!hsph__driver_is_ours(d)) {
		// A child after fork(): the thread is the parent's and its lock may be held there.
		hsph__mem_free(d);
		return;
	}
	pthread_mutex_lock(&d->lock);
	d->stop = 1;
	pthread_cond_signal(&d->wake);
	pthread_mutex_unlock(&d->lock);
	pthread_join(d->thread, NULL); // the thread runs a pending job to its end before it stops
	pthread_cond_destroy(&d->idle);
	pthread_cond_destroy(&d->wake);
	pthread_mutex_destroy(&d->lock);
	hsph__mem_free(d);
}
