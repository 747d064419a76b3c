/* A DM plugin in plain C (C99), built by the tests in four forms
 * (tests/CMakeLists.txt) to check hw/dm_plugin.h against the ABI:
 *   (no macro)               a working mirror that holds each command;
 *   TEST_DM_MISSING_SYMBOL   lacks nlcs_dm_read_back;
 *   TEST_DM_WRONG_VERSION    reports ABI version NLCS_DM_ABI_VERSION + 1;
 *   TEST_DM_FAILING_APPLY    every apply fails with a message.
 * Settings: "log" = a file to which open and each apply append one line
 * (what the mirror was asked to do, so a test sees whether it was
 * touched); "actuators" = the count to report (default nlcs.actuators);
 * "fail_open" = a reason to refuse to open. Any other key (but nlcs.*) is
 * refused, as a shim should. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hw/dm_plugin_abi.h"

struct nlcs_dm {
  int n;
  double* held;
  char log[1024];
  char error[256];
};

static void Log(const struct nlcs_dm* dm, const char* what) {
  FILE* f;
  if (dm->log[0] == '\0') return;
  f = fopen(dm->log, "a");
  if (f == NULL) return;
  fprintf(f, "%s\n", what);
  fclose(f);
}

int nlcs_dm_abi_version(void) {
#ifdef TEST_DM_WRONG_VERSION
  return NLCS_DM_ABI_VERSION + 1;
#else
  return NLCS_DM_ABI_VERSION;
#endif
}

nlcs_dm* nlcs_dm_open(const nlcs_dm_setting* settings, int num_settings, char* error, size_t error_size) {
  int i, n = -1, expected = -1;
  const char* log = "";
  struct nlcs_dm* dm;
  for (i = 0; i < num_settings; ++i) {
    const char* key = settings[i].key;
    const char* value = settings[i].value;
    if (strcmp(key, "log") == 0) {
      log = value;
    } else if (strcmp(key, "actuators") == 0) {
      n = atoi(value);
    } else if (strcmp(key, "nlcs.actuators") == 0) {
      expected = atoi(value);
    } else if (strcmp(key, "fail_open") == 0) {
      snprintf(error, error_size, "cannot reach the mirror: %s", value);
      return NULL;
    } else if (strncmp(key, "nlcs.", 5) != 0) {
      snprintf(error, error_size, "unknown setting '%s' (known: log, actuators, fail_open)", key);
      return NULL;
    }
  }
  if (n < 0) n = expected;
  if (n <= 0) {
    snprintf(error, error_size, "no actuator count (nlcs.actuators missing)");
    return NULL;
  }
  dm = calloc(1, sizeof *dm);
  if (dm == NULL || (dm->held = calloc((size_t)n, sizeof(double))) == NULL) {
    free(dm);
    snprintf(error, error_size, "out of memory");
    return NULL;
  }
  dm->n = n;
  snprintf(dm->log, sizeof dm->log, "%s", log);
  Log(dm, "open");
  return dm;
}

int nlcs_dm_num_actuators(nlcs_dm* dm) { return dm->n; }

int nlcs_dm_apply(nlcs_dm* dm, const double* command, int num_actuators) {
  if (num_actuators != dm->n) {
    snprintf(dm->error, sizeof dm->error, "%d values for %d actuators", num_actuators, dm->n);
    return NLCS_DM_ERROR;
  }
#ifdef TEST_DM_FAILING_APPLY
  (void)command;
  snprintf(dm->error, sizeof dm->error, "amplifier 2 reports an over-current (test plugin)\nsecond line");
  return NLCS_DM_ERROR;
#else
  Log(dm, "apply");
  memcpy(dm->held, command, (size_t)num_actuators * sizeof(double));
  dm->error[0] = '\0';
  return NLCS_DM_OK;
#endif
}

#ifndef TEST_DM_MISSING_SYMBOL
int nlcs_dm_read_back(nlcs_dm* dm, double* command, int num_actuators) {
  if (num_actuators != dm->n) {
    snprintf(dm->error, sizeof dm->error, "%d values for %d actuators", num_actuators, dm->n);
    return NLCS_DM_ERROR;
  }
  memcpy(command, dm->held, (size_t)num_actuators * sizeof(double));
  return NLCS_DM_OK;
}
#endif

const char* nlcs_dm_last_error(nlcs_dm* dm) { return dm->error; }

void nlcs_dm_close(nlcs_dm* dm) {
  if (dm == NULL) return;
  Log(dm, "close");
  free(dm->held);
  free(dm);
}
