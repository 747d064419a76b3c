/* A stand-in for the invented vendor SDK of docs/dm-plugin.md's worked shim,
 * so that the tests compile the shim exactly as the page prints it and load
 * it through nlcs (tests/CMakeLists.txt). A mirror of 32 actuators, serial
 * "BAX123", numbered in reverse of nlcs's order, taking at most 100 V. */
#ifndef ACME_DM_H_
#define ACME_DM_H_
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct AcmeHandle {
  int n;
  double volts[32];
  const char* error;
} AcmeHandle;

static inline AcmeHandle* acme_connect(const char* serial) {
  AcmeHandle* h;
  if (strcmp(serial, "BAX123") != 0) return NULL;
  h = (AcmeHandle*)calloc(1, sizeof *h);
  h->n = 32;
  h->error = "";
  return h;
}
static inline const char* acme_last_error(AcmeHandle* h) { return h == NULL ? "no mirror of that serial" : h->error; }
static inline int acme_actuator_count(AcmeHandle* h) { return h->n; }
static inline int acme_index_of(AcmeHandle* h, int k) { return h->n - 1 - k; }
static inline int acme_set_voltages(AcmeHandle* h, const double* volts, int n) {
  int k;
  for (k = 0; k < n; ++k) {
    if (!(fabs(volts[k]) <= 100.0)) {
      h->error = "a voltage beyond 100 V";
      return 1;
    }
  }
  memcpy(h->volts, volts, (size_t)n * sizeof *volts);
  return 0;
}
static inline void acme_disconnect(AcmeHandle* h) { free(h); }
#endif
