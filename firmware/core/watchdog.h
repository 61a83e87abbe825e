/* Host-link watchdog. No clock inside: elapsed time arrives through
 * hs_watchdog_tick(), so tests and simulators drive it exactly. */
#ifndef HS_WATCHDOG_H
#define HS_WATCHDOG_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    uint16_t timeout_ms;
    uint16_t quiet_ms; /* since the last feed */
    bool armed;
} hs_watchdog_t;

void hs_watchdog_init(hs_watchdog_t *w, uint16_t timeout_ms);
/* A valid host frame: restart the count and arm. */
void hs_watchdog_feed(hs_watchdog_t *w);
/* True exactly once when the host has been quiet for timeout_ms; it then stays
 * disarmed until the next feed. */
bool hs_watchdog_tick(hs_watchdog_t *w, uint16_t elapsed_ms);

#endif
