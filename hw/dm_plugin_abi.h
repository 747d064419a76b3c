/* The nlcs deformable-mirror plugin ABI, version 1: the C interface a shared
 * library implements so that nlcs drives a vendor's DM (scene key
 * dm.driver = "plugin", dm.plugin = "path/to/lib.so"). This header is the
 * reference; docs/dm-plugin.md shows a complete shim. It is plain C (C99),
 * and includes only <stddef.h>: a lab compiles its shim with any C or C++
 * compiler against its vendor's SDK, e.g.
 *
 *   cc -std=c99 -shared -fPIC -o libmydm.so mydm.c -I/path/to/nlcs -lvendor
 *
 * Symbols. The library exports every function declared below, with C
 * linkage and these exact names; nlcs resolves them with dlsym when the
 * scene is loaded and refuses a library that lacks any one (naming it).
 *
 * Order of calls. nlcs calls nlcs_dm_abi_version() first, before any other
 * symbol is used, and refuses a library whose answer differs from the
 * NLCS_DM_ABI_VERSION nlcs was built with. Then nlcs_dm_open once; on the
 * handle it returns nlcs_dm_num_actuators, then any sequence of
 * nlcs_dm_apply and nlcs_dm_read_back; nlcs_dm_close last. nlcs never calls
 * two functions at once (one thread at a time, never re-entrantly), and it
 * applies no command until open and every check succeeded.
 *
 * Units. A command is one double per active actuator, in metres of mirror
 * SURFACE (not of reflected wavefront), in the order and sign of the
 * scene's DM model (the active actuators of the dm.actuators x dm.actuators
 * grid under dm.mask, row-major: row = y, from the lower left; a positive
 * value is a positive bump of the model's surface). Converting metres to the
 * vendor's units (volts, DAC codes, fractions of stroke), and the vendor's
 * actuator numbering to this order, is the shim's job.
 *
 * Errors. Each function that can fail returns NLCS_DM_OK (0) on success and
 * NLCS_DM_ERROR (-1) on failure, after which nlcs_dm_last_error(handle)
 * returns one line (no newline) saying what failed and what to do, e.g.
 * "controller 3 did not answer within 100 ms (is it powered?)". A failed
 * apply must leave the mirror as it was or say so. nlcs reports the line
 * and the plugin's file; an apply that fails is retried per poke.
 */
#ifndef NLCS_HW_DM_PLUGIN_ABI_H_
#define NLCS_HW_DM_PLUGIN_ABI_H_

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The version of this interface. It changes whenever a function below
 * changes its meaning or signature; a plugin built against another version
 * is refused with both numbers. */
#define NLCS_DM_ABI_VERSION 1

#define NLCS_DM_OK 0
#define NLCS_DM_ERROR (-1)

/* Exported from a library built with -fvisibility=hidden too. */
#if defined(__GNUC__)
#define NLCS_DM_EXPORT __attribute__((visibility("default")))
#else
#define NLCS_DM_EXPORT
#endif

/* The plugin's own state for one opened mirror (opaque to nlcs). */
typedef struct nlcs_dm nlcs_dm;

/* One setting: the entries of the scene's dm.plugin_settings table, as
 * text (strings as written, numbers as TOML prints them, booleans as
 * "true"/"false"), sorted by key; then keys nlcs adds, all starting with
 * "nlcs.":
 *   nlcs.actuators  the active actuators the scene's DM model has (the
 *                   count nlcs_dm_num_actuators must report);
 *   nlcs.stroke_m   the scene's dm.stroke: metres of surface each way
 *                   (nlcs never sends a value beyond it);
 *   nlcs.scene      the effective scene as TOML text (what nlcs records).
 * A shim ignores the keys it does not use and rejects (NULL from open)
 * a dm.plugin_settings key it does not know. */
typedef struct nlcs_dm_setting {
  const char* key;
  const char* value;
} nlcs_dm_setting;

/* NLCS_DM_ABI_VERSION as the plugin was compiled. Called first; must not
 * touch the hardware. */
NLCS_DM_EXPORT int nlcs_dm_abi_version(void);

/* Connects to the mirror. `settings` holds `num_settings` entries, valid for
 * the duration of the call only (copy what you keep). On failure returns
 * NULL and writes one line (NUL-terminated, at most error_size bytes with
 * the NUL) into `error`. Must not move the mirror. */
NLCS_DM_EXPORT nlcs_dm* nlcs_dm_open(const nlcs_dm_setting* settings, int num_settings, char* error,
                      size_t error_size);

/* The number of actuators a command holds (> 0), or NLCS_DM_ERROR. nlcs
 * refuses a mirror whose count differs from its scene's DM model. */
NLCS_DM_EXPORT int nlcs_dm_num_actuators(nlcs_dm* dm);

/* Applies `command` (`num_actuators` doubles, m of surface each, all finite
 * and within +-nlcs.stroke_m) and returns once the mirror holds it (or the
 * driver has sent it; nlcs waits its settle time after the call).
 * NLCS_DM_OK or NLCS_DM_ERROR. */
NLCS_DM_EXPORT int nlcs_dm_apply(nlcs_dm* dm, const double* command, int num_actuators);

/* Writes into `command` (`num_actuators` doubles, m of surface) what the
 * mirror reports it holds: from its strain gauges or position sensors where
 * it has them, else the last command it accepted. NLCS_DM_OK or
 * NLCS_DM_ERROR. */
NLCS_DM_EXPORT int nlcs_dm_read_back(nlcs_dm* dm, double* command, int num_actuators);

/* The line describing the last failure on `dm`; "" if none. The string
 * belongs to the plugin and stays valid until the next call on `dm`. */
NLCS_DM_EXPORT const char* nlcs_dm_last_error(nlcs_dm* dm);

/* Releases the mirror (leaving it where the vendor's SDK leaves it on
 * disconnect) and frees `dm`. NULL is accepted and does nothing. */
NLCS_DM_EXPORT void nlcs_dm_close(nlcs_dm* dm);

#ifdef __cplusplus
}
#endif

#endif /* NLCS_HW_DM_PLUGIN_ABI_H_ */
