/* Board harness on libsimavr: the real ELF on an ATmega128, its two UARTs and
 * watched pins connected to bounded buffers that the host side drains.
 *
 * Everything runs inside hs_sim_run() without calling back into the caller:
 * the caller queues bytes to inject, runs to a cycle, and drains the events
 * (UART output bytes, pin edges, resets) that were recorded with their cycle.
 * Cycles are counted monotonically across watchdog resets.
 * This header is parsed by cffi (helisnake/sim/harness_build.py): plain C,
 * no preprocessor beyond the include guard.
 */
#ifndef HS_SIM_HARNESS_H
#define HS_SIM_HARNESS_H

#include <stdint.h>

typedef struct hs_sim hs_sim_t;

enum {
    HS_EV_HOST_TX = 1, /* firmware wrote UDR0: value = byte, aux = UART0 bps */
    HS_EV_BUS_TX = 2,  /* firmware wrote UDR1: value = byte, aux = UART1 bps */
    HS_EV_PIN = 3,     /* watched pin changed: value = level, aux = pin tag */
    HS_EV_RESET = 4,   /* the core was reset (watchdog) */
    HS_EV_BUS_RX = 5,  /* a byte was delivered to UART1 RX: value = byte, aux = flags */
    HS_EV_BUS_TXC = 6  /* simavr raised UART1's TXC flag (its TX pump retired the last byte) */
};

/* For HS_EV_BUS_TX, start..until is the byte on simavr's wire, read from simavr's
 * own transmitter state at the write: it starts at the write, or when the byte
 * ahead of it retires, and ends at the TX pump tick that retires it, where simavr
 * raises UDRE and TXC (not a fixed byte-time after the write: the pump keeps
 * its phase across idle ticks). Other kinds leave them 0. */
typedef struct {
    uint64_t cycle;
    uint64_t start, until;
    uint32_t aux;
    uint16_t value;
    uint8_t kind;
} hs_sim_event_t;

/* Why hs_sim_run() returned (bit set). */
enum {
    HS_STOP_LIMIT = 0x01,   /* reached the cycle limit */
    HS_STOP_EVENT = 0x02,   /* an event kind in stop_mask was recorded */
    HS_STOP_FULL = 0x04,    /* the event buffer is nearly full: drain it */
    HS_STOP_DONE = 0x08,    /* firmware stopped (sleep with interrupts off) */
    HS_STOP_CRASHED = 0x10  /* simavr reported a crash; see hs_sim_error() */
};

/* stop_mask bits: 1 << HS_EV_*. */

/* Loads elf_path (must carry or be given the atmega128 at freq_hz). Returns NULL
 * and a message in err on failure. */
hs_sim_t *hs_sim_new(const char *elf_path, uint32_t freq_hz, char *err, int err_len);
void hs_sim_free(hs_sim_t *s);

uint64_t hs_sim_cycle(const hs_sim_t *s);
uint32_t hs_sim_frequency(const hs_sim_t *s);
int hs_sim_run(hs_sim_t *s, uint64_t until_cycle, uint32_t stop_mask);
const char *hs_sim_error(const hs_sim_t *s);

/* Watch pin `bit` of port letter `port` ('A'..'G'). flags: HS_PIN_RECORD records
 * each edge as HS_EV_PIN with aux = tag; HS_PIN_STOP also makes hs_sim_run()
 * stop on it (with HS_EV_PIN in stop_mask). The time it spent high is always
 * counted (hs_sim_pin_high_cycles), so a busy pin costs no events. */
enum { HS_PIN_RECORD = 1, HS_PIN_STOP = 2 };
int hs_sim_watch_pin(hs_sim_t *s, char port, int bit, uint32_t tag, int flags);
int hs_sim_pin_level(const hs_sim_t *s, char port, int bit);
uint64_t hs_sim_pin_high_cycles(hs_sim_t *s, uint32_t tag);

/* Bytes for UART n (0 host, 1 bus), delivered one per cycles_per_byte starting
 * no earlier than at_cycle (0: as soon as possible). flags 0x8000 marks a
 * framing error (baud mismatch). Returns how many fit in the bounded queue. */
int hs_sim_inject(hs_sim_t *s, int uart, uint64_t at_cycle, uint32_t cycles_per_byte,
                  const uint8_t *bytes, int n, uint16_t flags);
int hs_sim_inject_pending(const hs_sim_t *s, int uart);
/* The configured line rate of UART n from UBRRn, U2Xn (bit/s), and RXEN/TXEN. */
double hs_sim_uart_bps(const hs_sim_t *s, int uart);
int hs_sim_uart_enabled(const hs_sim_t *s, int uart);

int hs_sim_drain(hs_sim_t *s, hs_sim_event_t *out, int max);

/* Fault injection: park the CPU in an endless loop in unused flash, as a hung
 * main loop would be. Interrupts stay as they were when keep_interrupts. */
void hs_sim_force_hang(hs_sim_t *s, int keep_interrupts);
uint32_t hs_sim_resets(const hs_sim_t *s);
/* Fault injection: a reset other than the watchdog's, as the chip sees it:
 * the core and its I/O reset, SRAM kept (a power-on leaves SRAM undefined on
 * the chip; keeping it is the case the firmware must not trust), then MCUCSR
 * set to mcucsr: 0x01 PORF power-on, 0x02 EXTRF reset pin, 0x04 BORF brown-out.
 * Recorded as HS_EV_RESET like a watchdog reset. */
void hs_sim_reset(hs_sim_t *s, uint8_t mcucsr);
/* Fault injection: the SRAM byte at data address addr; value >= 0 writes it first
 * (a bit flipped by a brown-out). -1 on a bad address. */
int hs_sim_sram(hs_sim_t *s, uint16_t addr, int value);

/* Fault injection: the CPU never sees the next n TXC flags of UART1 (as if
 * the interrupt were lost); the events are still recorded. */
void hs_sim_drop_txc(hs_sim_t *s, uint32_t n);
uint32_t hs_sim_txc_dropped(const hs_sim_t *s);
/* The EEPROM's cell write time (the chip's 8.5 ms), which simavr leaves out:
 * EEWE then reads busy that long after each write. 0, the default: simavr's own. */
void hs_sim_eeprom_write_us(hs_sim_t *s, uint32_t us);
/* Copies n bytes of the EEPROM from addr; returns n, or 0 on a bad range. */
int hs_sim_eeprom_read(hs_sim_t *s, uint16_t addr, uint8_t *out, int n);

uint32_t hs_sim_pc(const hs_sim_t *s);

/* Cycle profile: while cycles_per_word is set, each instruction's cycles
 * (with any interrupt entry that followed it) are added to the flash word it
 * ran from, cycles_per_word[pc / 2] for words below `words`; cycles spent
 * asleep go to hs_sim_profile_asleep() instead. NULL stops it. The caller
 * owns the buffer. */
void hs_sim_profile(hs_sim_t *s, uint32_t *cycles_per_word, uint32_t words);
uint64_t hs_sim_profile_asleep(const hs_sim_t *s);
/* Instruction trace: while pairs is set, each step's (cycle, low 32 bits;
 * pc, bytes) is stored until cap pairs are held; hs_sim_trace_count() says
 * how many. NULL stops it. */
void hs_sim_trace(hs_sim_t *s, uint32_t *pairs, uint32_t cap);
uint32_t hs_sim_trace_count(const hs_sim_t *s);

/* The VL53L1X on the TWI (address 0x29), absent until fitted. present 0: its
 * address is not acknowledged (unplugged); garbage: it answers with a wrong
 * model id. measure: one result while the firmware has it ranging (returns 0
 * when it is not): RESULT__RANGE_STATUS = device_status, the range in mm, data
 * ready raised. reg: a register as the firmware left it. */
void hs_sim_tof_fit(hs_sim_t *s, int present, int garbage);
int hs_sim_tof_measure(hs_sim_t *s, uint8_t device_status, uint16_t range_mm);
int hs_sim_tof_reg(const hs_sim_t *s, uint16_t index);

#endif
