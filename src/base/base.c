// Result strings and version: the functions declared in hemosph/base.h.
#include "hemosph/base.h"

const char *hsph_result_string(hsph_result result)
{
	switch (result) {
	case HSPH_OK: return "ok";
	case HSPH_ERROR_INVALID_ARGUMENT: return "invalid argument";
	case HSPH_ERROR_OUT_OF_MEMORY: return "out of memory";
	case HSPH_ERROR_IO: return "input/output error";
	case HSPH_ERROR_PARSE: return "malformed input";
	case HSPH_ERROR_UNSTABLE: return "simulation became unstable";
	case HSPH_ERROR_LIMIT: return "limit reached";
	case HSPH_ERROR_STATE: return "not allowed in the current state";
	case HSPH_ERROR_NOT_FOUND: return "not found";
	case HSPH_ERROR_UNSUPPORTED: return "not supported by this build";
	}
	return "unknown result code";
}

int hsph_version_number(void)
{
	return HSPH_VERSION_NUMBER;
}

const char *hsph_version_string(void)
{
	return HSPH_VERSION_STRING;
}
