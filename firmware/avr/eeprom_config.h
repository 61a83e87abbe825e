/* The bridge config in EEPROM: one length byte, then the core's CRC-checked
 * image (hs_config_serialize). Writes go out one byte per main-loop pass while
 * the EEPROM is ready, so an 8.5 ms cell write never stalls the bus or the
 * hardware watchdog. A write cut short by a reset fails the CRC at the next
 * boot and the defaults apply. */
#ifndef HS_EEPROM_CONFIG_H
#define HS_EEPROM_CONFIG_H

#include <stdbool.h>

#include "bridge.h"

/* Fills cfg from EEPROM; false (and cfg = defaults) when the image is bad. */
bool eeprom_config_load(hs_config_t *cfg);
/* Queues cfg for writing; a newer store replaces one still in progress. */
void eeprom_config_store(const hs_config_t *cfg);
/* Writes at most one changed byte if the EEPROM is idle. */
void eeprom_config_poll(void);

#endif
