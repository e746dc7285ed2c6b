// The process-wide log and misuse hooks (host.h: hsph_set_log, hsph_set_misuse_handler). In base/ so
// that every layer can report without calling up into the world.
#include "base/hooks.h"

#include <stdio.h>

static hsph_log_fn *log_sink;
static hsph_log_level log_min_level = HSPH_LOG_WARNING;
static void *log_user;
static hsph_misuse_fn *misuse_handler;
static void *misuse_user;

void hsph_set_log(hsph_log_fn *log, hsph_log_level min_level, void *user)
{
	log_sink = log;
	log_min_level = min_level;
	log_user = user;
}

void hsph_set_misuse_handler(hsph_misuse_fn *handler, void *user)
{
	misuse_handler = handler;
	misuse_user = user;
}

void hsph__log(hsph_log_level level, const char *message)
{
	if (log_sink != NULL && level >= log_min_level)
		log_sink(level, message, log_user);
}

void hsph__misuse(const char *function, const char *message)
{
	if (misuse_handler != NULL)
		misuse_handler(function, message, misuse_user);
	if (log_sink != NULL && HSPH_LOG_ERROR >= log_min_level) {
		char line[512];
		snprintf(line, sizeof line, "misuse: %s: %s", function, message);
		log_sink(HSPH_LOG_ERROR, line, log_user);
	}
}
