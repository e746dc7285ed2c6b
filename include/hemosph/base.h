/// @file base.h
/// @brief Export macro, version, result codes. Every other hemosph header includes this one.
///
/// Everything a host may rely on is in `include/hemosph/`; what is not in a public header is not API.
/// All exported symbols start with `hsph_`, all macros with `HSPH_`.
#ifndef HEMOSPH_BASE_H
#define HEMOSPH_BASE_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32) && defined(HSPH_BUILD_DLL)
#define HSPH_API __declspec(dllexport)
#elif defined(_WIN32) && defined(HSPH_USE_DLL)
#define HSPH_API __declspec(dllimport)
#elif defined(__GNUC__)
#define HSPH_API __attribute__((visibility("default")))
#else
#define HSPH_API
#endif

#ifdef __cplusplus
#define HSPH_C_BEGIN extern "C" {
#define HSPH_C_END }
#else
#define HSPH_C_BEGIN
#define HSPH_C_END
#endif

/// @defgroup version Version
/// The header version is what the host was compiled against; hsph_version_number() is the library that
/// is loaded. A host should check that the major numbers agree: the major rises with every ABI break,
/// together with the SONAME major (1.0.0, SONAME libhemosph.so.1: the typed object ids of id.h;
/// tests/abi/README.md keeps the history).
/// @{
#define HSPH_VERSION_MAJOR 1
#define HSPH_VERSION_MINOR 0
#define HSPH_VERSION_PATCH 0
#define HSPH_VERSION_STRING "1.0.0"
/// major * 10000 + minor * 100 + patch, as sqlite3's SQLITE_VERSION_NUMBER.
#define HSPH_VERSION_NUMBER (HSPH_VERSION_MAJOR * 10000 + HSPH_VERSION_MINOR * 100 + HSPH_VERSION_PATCH)
/// @}

HSPH_C_BEGIN

/// @defgroup results Result codes
/// Values are pinned: they never change meaning and new codes are only appended.
/// @{
typedef enum hsph_result {
	HSPH_OK = 0,
	/// A NULL or destroyed handle, an uninitialised definition struct, a NaN or out-of-range parameter.
	HSPH_ERROR_INVALID_ARGUMENT = 1,
	/// An allocation failed; the world is unchanged.
	HSPH_ERROR_OUT_OF_MEMORY = 2,
	/// A file could not be opened, read or written.
	HSPH_ERROR_IO = 3,
	/// A scene or data file is malformed (the message names file, line and key).
	HSPH_ERROR_PARSE = 4,
	/// The simulation blew up (NaN/Inf or runaway values); the message names the particle and quantity.
	HSPH_ERROR_UNSTABLE = 5,
	/// A limit was reached (particle count, grid size).
	HSPH_ERROR_LIMIT = 6,
	/// The call is not allowed in the world's current state (e.g. from inside a step).
	HSPH_ERROR_STATE = 7,
	/// The thing asked for does not exist (particle id, section, plugin symbol).
	HSPH_ERROR_NOT_FOUND = 8,
	/// A feature that this build does not have (e.g. rendering without OSMesa).
	HSPH_ERROR_UNSUPPORTED = 9
} hsph_result;

/// A static English string for a result code; never NULL (unknown codes give "unknown result code").
HSPH_API const char *hsph_result_string(hsph_result result);
/// @}

/// Version of the library that is linked or loaded: major * 10000 + minor * 100 + patch.
HSPH_API int hsph_version_number(void);
/// Version of the library that is linked or loaded, e.g. "1.0.0".
HSPH_API const char *hsph_version_string(void);

HSPH_C_END

#endif
