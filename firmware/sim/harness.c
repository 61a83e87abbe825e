/* Board harness on libsimavr; see harness.h. */
#include "harness.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <simavr/avr_eeprom.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_twi.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_interrupts.h>
#include <simavr/sim_regbit.h>

#define EV_CAP 65536u
#define EV_SLACK 256u /* stop with HS_STOP_FULL this close to full */
#define INJ_CAP 4096u
#define MAX_PINS 8

/* ATmega128 data-space addresses (datasheet register summary). */
static const uint16_t R_UCSRA[2] = {0x2B, 0x9B};
static const uint16_t R_UCSRB[2] = {0x2A, 0x9A};
static const uint16_t R_UBRRL[2] = {0x29, 0x99};
static const uint16_t R_UBRRH[2] = {0x90, 0x98};
#define BIT_U2X 1
#define BIT_RXEN 4
#define BIT_TXEN 3

typedef struct {
    uint64_t at; /* earliest start cycle, 0 = when the line is free */
    uint32_t cpb;
    uint16_t val;
} inj_entry_t;

typedef struct {
    struct hs_sim *s;
    int uart;
    inj_entry_t q[INJ_CAP];
    uint32_t head, count;
    uint64_t free_at; /* the previous byte's stop bit has left by then */
    int armed;
    avr_irq_t *input;
} inj_t;

typedef struct {
    struct hs_sim *s;
    char port;
    int bit;
    uint32_t tag;
    int flags;
    int level;
    uint64_t rose_at, high_cycles;
} pin_t;

/* The height sensor on the TWI: a VL53L1X as its register protocol shows it to
 * the bus master (ST's datasheet DocID031281 and ultra-lite driver). A register
 * file indexed by 16-bit addresses, auto-incrementing; a write sets the index
 * from its first two bytes and stores the rest. What the harness models beyond
 * storage: the boot flag and model id, ranging started and stopped by
 * SYSTEM__MODE_START, a measurement (hs_sim_tof_measure) landing in
 * RESULT__RANGE_STATUS and the range registers and raising data ready in
 * GPIO__TIO_HV_STATUS (polarity per GPIO_HV_MUX__CTRL bit 4), cleared by
 * SYSTEM__INTERRUPT_CLEAR. Failures: absent (its address is not acknowledged)
 * or garbage (it answers with a wrong model id). */
#define TOF_ADDR 0x29u
#define TOF_REGS 0x200u
#define TOF_MUX_CTRL 0x0030u
#define TOF_TIO_STATUS 0x0031u
#define TOF_INT_CLEAR 0x0086u
#define TOF_MODE_START 0x0087u
#define TOF_RANGE_STATUS 0x0089u
#define TOF_RANGE_MM 0x0096u
#define TOF_OSC_CAL 0x00DEu
#define TOF_SYSTEM_STATUS 0x00E5u
#define TOF_MODEL_ID 0x010Fu

typedef struct {
    avr_irq_t *irq; /* TWI_IRQ_INPUT / TWI_IRQ_OUTPUT of the part */
    uint8_t reg[TOF_REGS];
    uint16_t index;
    uint8_t selected; /* the SLA+R/W byte we acknowledged; 0: not addressed */
    uint8_t written;  /* bytes of this write transaction */
    int present, garbage;
    uint32_t measurements; /* results put in the registers while ranging */
} tof_t;

struct hs_sim {
    avr_t *avr;
    elf_firmware_t fw;
    uint64_t base, last_raw;
    hs_sim_event_t ev[EV_CAP];
    uint32_t ev_head, ev_count;
    uint32_t stop_mask, stop_hit;
    inj_t inj[2];
    pin_t pins[MAX_PINS];
    int n_pins;
    uint32_t resets;
    uint32_t drop_txc; /* TXC raises still to hide from the CPU (hs_sim_drop_txc) */
    uint32_t txc_dropped;
    avr_uart_t *bus_uart;
    avr_cycle_timer_t tx_pump; /* simavr's static avr_uart_txc_raise */
    int need_rearm, dead;
    void (*core_reset)(avr_t *);
    tof_t tof;
    avr_io_write_t eecr_write; /* simavr's EEPROM control handler, wrapped (hs_sim_eeprom_write_us) */
    void *eecr_param;
    uint32_t ee_write_us;
    uint32_t *prof;      /* hs_sim_profile: cycles per flash word, or NULL */
    uint32_t prof_words;
    uint64_t prof_asleep;
    uint32_t *trace;     /* hs_sim_trace: (cycle low word, pc) pairs, or NULL */
    uint32_t trace_cap, trace_n;
    char error[320];
};

static uint8_t tof_ready_level(const tof_t *t)
{
    return (t->reg[TOF_MUX_CTRL] & 0x10u) ? 0u : 1u; /* bit 4 set: active low */
}

static void tof_id(tof_t *t)
{
    t->reg[TOF_MODEL_ID] = t->garbage ? 0x5Au : 0xEAu;
    t->reg[TOF_MODEL_ID + 1] = t->garbage ? 0x00u : 0xCCu;
}

static void tof_write(tof_t *t, uint8_t v)
{
    uint16_t i = (uint16_t)(t->index % TOF_REGS);
    t->reg[i] = v;
    if (i == TOF_INT_CLEAR && (v & 1u))
        t->reg[TOF_TIO_STATUS] = (uint8_t)((t->reg[TOF_TIO_STATUS] & ~1u) | (tof_ready_level(t) ^ 1u));
    t->index++;
}

static void tof_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    tof_t *t = param;
    avr_twi_msg_irq_t v;
    v.u.v = value;
    if (v.u.twi.msg & TWI_COND_STOP)
        t->selected = 0;
    if (v.u.twi.msg & TWI_COND_START) {
        t->selected = 0;
        t->written = 0;
        if ((v.u.twi.addr >> 1) == TOF_ADDR && t->present) {
            t->selected = v.u.twi.addr;
            avr_raise_irq(t->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, t->selected, 1));
        }
    }
    if (!t->selected)
        return;
    if (v.u.twi.msg & TWI_COND_WRITE) {
        avr_raise_irq(t->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, t->selected, 1));
        if (t->written < 2)
            t->index = (uint16_t)(t->written ? (t->index << 8) | v.u.twi.data : v.u.twi.data);
        else
            tof_write(t, v.u.twi.data);
        t->written++;
    }
    if (v.u.twi.msg & TWI_COND_READ) {
        uint8_t data = t->reg[t->index % TOF_REGS];
        t->index++;
        avr_raise_irq(t->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, t->selected, data));
    }
}

static void tof_attach(hs_sim_t *s)
{
    static const char *names[2] = {"8<tof.in", "32>tof.out"};
    tof_t *t = &s->tof;
    t->irq = avr_alloc_irq(&s->avr->irq_pool, 0, 2, names);
    avr_irq_register_notify(t->irq + TWI_IRQ_OUTPUT, tof_hook, t);
    avr_connect_irq(t->irq + TWI_IRQ_INPUT, avr_io_getirq(s->avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
    avr_connect_irq(avr_io_getirq(s->avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT), t->irq + TWI_IRQ_OUTPUT);
    t->reg[TOF_SYSTEM_STATUS] = 0x01; /* booted */
    t->reg[TOF_OSC_CAL] = 0x00;       /* an oscillator calibration (0x00C8) the period is scaled by */
    t->reg[TOF_OSC_CAL + 1] = 0xC8;
    tof_id(t);
}

void hs_sim_tof_fit(hs_sim_t *s, int present, int garbage)
{
    s->tof.present = present;
    s->tof.garbage = garbage;
    tof_id(&s->tof);
}

int hs_sim_tof_measure(hs_sim_t *s, uint8_t device_status, uint16_t range_mm)
{
    tof_t *t = &s->tof;
    if (t->reg[TOF_MODE_START] != 0x40u)
        return 0; /* not ranging: nothing is measured */
    t->reg[TOF_RANGE_STATUS] = device_status;
    t->reg[TOF_RANGE_MM] = (uint8_t)(range_mm >> 8);
    t->reg[TOF_RANGE_MM + 1] = (uint8_t)range_mm;
    t->reg[TOF_TIO_STATUS] = (uint8_t)((t->reg[TOF_TIO_STATUS] & ~1u) | tof_ready_level(t));
    t->measurements++;
    return 1;
}

int hs_sim_tof_reg(const hs_sim_t *s, uint16_t index) { return s->tof.reg[index % TOF_REGS]; }

#define MCUCSR_DATA_ADDR 0x54 /* ATmega128 MCUCSR: I/O 0x34 */
#define EECR_DATA_ADDR 0x3C   /* ATmega128 EECR: I/O 0x1C */
#define EECR_EEWE 0x02
static void on_eecr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param);

/* simavr's logger has no user pointer; the last message is kept per process. */
static char last_log[256];

static void quiet_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
    (void)avr;
    if (level <= LOG_WARNING)
        vsnprintf(last_log, sizeof last_log, fmt, ap);
}

static uint64_t sim_now(hs_sim_t *s)
{
    uint64_t raw = s->avr->cycle;
    if (raw < s->last_raw) /* a reset restarted simavr's count */
        s->base += s->last_raw;
    s->last_raw = raw;
    return s->base + raw;
}

static hs_sim_event_t *record(hs_sim_t *s, uint8_t kind, uint16_t value, uint32_t aux)
{
    static hs_sim_event_t lost;
    if (s->ev_count == EV_CAP) /* cannot happen while run() honours EV_SLACK */
        return &lost;
    hs_sim_event_t *e = &s->ev[(s->ev_head + s->ev_count) % EV_CAP];
    e->cycle = sim_now(s);
    e->start = e->until = 0;
    e->kind = kind;
    e->value = value;
    e->aux = aux;
    s->ev_count++;
    if (s->stop_mask & (1u << kind))
        s->stop_hit = 1;
    return e;
}

double hs_sim_uart_bps(const hs_sim_t *s, int uart)
{
    const uint8_t *d = s->avr->data;
    unsigned ubrr = d[R_UBRRL[uart]] | ((d[R_UBRRH[uart]] & 0x0F) << 8);
    unsigned div = (d[R_UCSRA[uart]] & (1u << BIT_U2X)) ? 8u : 16u;
    return (double)s->avr->frequency / (div * (ubrr + 1u));
}

int hs_sim_uart_enabled(const hs_sim_t *s, int uart)
{
    uint8_t b = s->avr->data[R_UCSRB[uart]];
    return ((b >> BIT_RXEN) & 1) | (((b >> BIT_TXEN) & 1) << 1);
}

static void on_host_tx(avr_irq_t *irq, uint32_t value, void *param)
{
    hs_sim_t *s = param;
    (void)irq;
    record(s, HS_EV_HOST_TX, value & 0xFF, (uint32_t)hs_sim_uart_bps(s, 0));
}

/* The next tick of simavr's TX pump (raw cycle), if it is running. */
static int tx_pump_next(const hs_sim_t *s, avr_cycle_count_t *when)
{
    for (avr_cycle_timer_slot_p t = s->avr->cycle_timers.timer; t; t = t->next)
        if (t->timer == s->tx_pump && t->param == s->bus_uart) {
            *when = t->when;
            return 1;
        }
    return 0;
}

/* Called from simavr's UDR1 write before it queues the byte (tx_cnt++) and, if
 * its pump is idle, starts the pump one byte-time on. Each pump tick retires
 * one queued byte, so this byte ends tx_cnt ticks after the next one. */
static void on_bus_tx(avr_irq_t *irq, uint32_t value, void *param)
{
    hs_sim_t *s = param;
    (void)irq;
    avr_uart_t *u = s->bus_uart;
    hs_sim_event_t *e = record(s, HS_EV_BUS_TX, value & 0xFF, (uint32_t)hs_sim_uart_bps(s, 1));
    uint64_t base = e->cycle - s->avr->cycle;
    avr_cycle_count_t tick;
    int running = tx_pump_next(s, &tick);
    if (running && u->tx_cnt == 0 && tick - s->avr->cycle < u->cycles_per_byte / 2u) {
        /* The line has idled for more than half a byte (the byte came late,
         * after an interrupt held the UDRE handler up): on the chip it starts
         * now and lasts a whole frame. simavr would end it at its pump's next
         * tick, a few cycles on, and raise TXC before the firmware's next
         * instruction; re-phase the pump to the chip's timing. Bytes written
         * in time keep simavr's phase, its model of the double buffer. */
        avr_cycle_timer_cancel(s->avr, s->tx_pump, u);
        avr_cycle_timer_register(s->avr, u->cycles_per_byte, s->tx_pump, u);
        running = tx_pump_next(s, &tick);
    }
    uint64_t next = running ? base + tick : e->cycle + u->cycles_per_byte;
    e->until = next + (uint64_t)u->tx_cnt * u->cycles_per_byte;
    e->start = u->tx_cnt ? e->until - u->cycles_per_byte : e->cycle;
}

static void on_bus_txc(avr_irq_t *irq, uint32_t value, void *param)
{
    hs_sim_t *s = param;
    (void)irq;
    if (!value) /* simavr skips the notification while the TXC vector is still pending */
        return;
    record(s, HS_EV_BUS_TXC, 0, 0);
    if (s->drop_txc && avr_regbit_get(s->avr, s->bus_uart->txc.enable)) {
        /* A TXC the CPU never sees. simavr notifies before it marks the
         * vector pending, so clearing that here would not hold: the flag is
         * cleared and the enable bit too, which makes simavr discard the
         * pending vector as masked. The firmware writes TXCIE afresh for its
         * next packet's last byte. */
        s->drop_txc--;
        s->txc_dropped++;
        avr_regbit_clear(s->avr, s->bus_uart->txc.raised);
        avr_regbit_clear(s->avr, s->bus_uart->txc.enable);
    }
}

static avr_uart_t *find_uart(avr_t *avr, char name)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (io->kind && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == name)
            return (avr_uart_t *)io;
    return NULL;
}

/* simavr's TX pump callback is static: learn its address from the cycle timer
 * that a UDR write through simavr's own handler starts, before the firmware
 * runs, then undo that write (queue, pump, UDRE flag) as its reset would. */
static avr_cycle_timer_t learn_tx_pump(avr_t *avr, avr_uart_t *u)
{
    avr_cycle_timer_t before[MAX_CYCLE_TIMERS], found = NULL;
    int n = 0;
    for (avr_cycle_timer_slot_p t = avr->cycle_timers.timer; t; t = t->next)
        if (t->param == u && n < MAX_CYCLE_TIMERS)
            before[n++] = t->timer;
    unsigned io = AVR_DATA_TO_IO(u->r_udr);
    uint8_t ucsrb = avr->data[u->r_ucsrb];
    avr_regbit_set(avr, u->txen);
    avr->io[io].w.c(avr, u->r_udr, 0, avr->io[io].w.param);
    avr->data[u->r_ucsrb] = ucsrb;
    for (avr_cycle_timer_slot_p t = avr->cycle_timers.timer; t && !found; t = t->next) {
        int old = 0;
        for (int i = 0; i < n; i++)
            old |= before[i] == t->timer;
        if (t->param == u && !old)
            found = t->timer;
    }
    if (found)
        avr_cycle_timer_cancel(avr, found, u);
    u->tx_cnt = 0;
    avr_regbit_set(avr, u->udrc.raised);
    return found;
}

static void on_pin(avr_irq_t *irq, uint32_t value, void *param)
{
    pin_t *p = param;
    (void)irq;
    int level = value ? 1 : 0;
    if (level == p->level)
        return;
    hs_sim_t *s = p->s;
    uint64_t now = sim_now(s);
    if (level)
        p->rose_at = now;
    else
        p->high_cycles += now - p->rose_at;
    p->level = level;
    if (!(p->flags & HS_PIN_RECORD))
        return;
    uint32_t mask = s->stop_mask;
    if (!(p->flags & HS_PIN_STOP))
        s->stop_mask &= ~(1u << HS_EV_PIN);
    record(s, HS_EV_PIN, (uint16_t)level, p->tag);
    s->stop_mask = mask;
}

uint64_t hs_sim_pin_high_cycles(hs_sim_t *s, uint32_t tag)
{
    for (int i = 0; i < s->n_pins; i++) {
        pin_t *p = &s->pins[i];
        if (p->tag == tag)
            return p->high_cycles + (p->level ? sim_now(s) - p->rose_at : 0);
    }
    return 0;
}

static void arm(inj_t *q);

static avr_cycle_count_t inj_fire(avr_t *avr, avr_cycle_count_t when, void *param)
{
    inj_t *q = param;
    hs_sim_t *s = q->s;
    (void)avr;
    uint64_t now = sim_now(s);
    if (q->count == 0) {
        q->armed = 0;
        return 0;
    }
    inj_entry_t *e = &q->q[q->head];
    uint64_t due = e->at > q->free_at ? e->at : q->free_at;
    if (due > now)
        return when + (due - now);
    /* the real receiver ignores a line it has not enabled: the byte is lost */
    if (s->avr->data[R_UCSRB[q->uart]] & (1u << BIT_RXEN)) {
        avr_raise_irq(q->input, e->val);
        if (q->uart == 1)
            record(s, HS_EV_BUS_RX, e->val & 0xFF, e->val & 0xFF00);
    }
    q->free_at = now + e->cpb;
    q->head = (q->head + 1) % INJ_CAP;
    q->count--;
    if (q->count == 0) {
        q->armed = 0;
        return 0;
    }
    e = &q->q[q->head];
    due = e->at > q->free_at ? e->at : q->free_at;
    return when + (due > now ? due - now : 1);
}

static void arm(inj_t *q)
{
    if (q->armed || q->count == 0)
        return;
    hs_sim_t *s = q->s;
    uint64_t now = sim_now(s);
    inj_entry_t *e = &q->q[q->head];
    uint64_t due = e->at > q->free_at ? e->at : q->free_at;
    avr_cycle_timer_register(s->avr, due > now ? due - now : 1, inj_fire, q);
    q->armed = 1;
}

static void clear_uart_flags(avr_t *avr)
{
    for (char u = '0'; u <= '1'; u++) {
        uint32_t f = 0;
        avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS(u), &f);
        f &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
        avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(u), &f);
    }
}

/* The core reset hook has no user pointer either; few boards live at once. */
#define MAX_BOARDS 64
static hs_sim_t *boards[MAX_BOARDS];

static void on_reset(avr_t *avr)
{
    for (int i = 0; i < MAX_BOARDS; i++) {
        hs_sim_t *s = boards[i];
        if (!s || s->avr != avr)
            continue;
        if (s->core_reset)
            s->core_reset(avr);
        s->resets++;
        /* cycle timers are cleared after this hook runs: re-arm from run() */
        s->need_rearm = 1;
        record(s, HS_EV_RESET, 0, 0);
    }
}

static void rearm(hs_sim_t *s)
{
    s->need_rearm = 0;
    clear_uart_flags(s->avr);
    for (int u = 0; u < 2; u++) {
        s->inj[u].armed = 0;
        s->inj[u].free_at = 0;
        arm(&s->inj[u]);
    }
}

/* Sleeping is simulated time only: never usleep() in the host. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

hs_sim_t *hs_sim_new(const char *elf_path, uint32_t freq_hz, char *err, int err_len)
{
    avr_global_logger_set(quiet_logger);
    int slot = -1;
    for (int i = 0; i < MAX_BOARDS && slot < 0; i++)
        if (!boards[i])
            slot = i;
    if (slot < 0) {
        snprintf(err, (size_t)err_len, "more than %d boards alive", MAX_BOARDS);
        return NULL;
    }
    hs_sim_t *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, (size_t)err_len, "out of memory");
        return NULL;
    }
    if (elf_read_firmware(elf_path, &s->fw) != 0) {
        snprintf(err, (size_t)err_len, "cannot read ELF %s", elf_path);
        free(s);
        return NULL;
    }
    if (s->fw.mmcu[0] && strcmp(s->fw.mmcu, "atmega128") != 0) {
        snprintf(err, (size_t)err_len, "%s is built for %s, not atmega128", elf_path, s->fw.mmcu);
        free(s);
        return NULL;
    }
    s->avr = avr_make_mcu_by_name("atmega128");
    if (!s->avr) {
        snprintf(err, (size_t)err_len, "simavr has no atmega128 core");
        free(s);
        return NULL;
    }
    avr_init(s->avr);
    s->fw.frequency = freq_hz;
    avr_load_firmware(s->avr, &s->fw);
    s->avr->sleep = no_sleep;
    s->avr->log = LOG_NONE;
    clear_uart_flags(s->avr);
    s->bus_uart = find_uart(s->avr, '1');
    s->tx_pump = s->bus_uart && s->bus_uart->r_udr && s->avr->io[AVR_DATA_TO_IO(s->bus_uart->r_udr)].w.c
                     ? learn_tx_pump(s->avr, s->bus_uart)
                     : NULL;
    if (!s->tx_pump) {
        snprintf(err, (size_t)err_len, "cannot find simavr's UART1 transmitter");
        avr_terminate(s->avr);
        free(s->avr);
        free(s);
        return NULL;
    }

    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_host_tx, s);
    avr_irq_register_notify(s->bus_uart->txc.irq + AVR_INT_IRQ_PENDING, on_bus_txc, s);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUTPUT), on_bus_tx, s);
    for (int u = 0; u < 2; u++) {
        s->inj[u].s = s;
        s->inj[u].uart = u;
        s->inj[u].input = avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0' + u), UART_IRQ_INPUT);
    }
    s->core_reset = s->avr->reset;
    s->avr->reset = on_reset;
    tof_attach(s);
    s->eecr_write = s->avr->io[AVR_DATA_TO_IO(EECR_DATA_ADDR)].w.c;
    s->eecr_param = s->avr->io[AVR_DATA_TO_IO(EECR_DATA_ADDR)].w.param;
    if (s->eecr_write) {
        s->avr->io[AVR_DATA_TO_IO(EECR_DATA_ADDR)].w.c = on_eecr_write;
        s->avr->io[AVR_DATA_TO_IO(EECR_DATA_ADDR)].w.param = s;
    }
    boards[slot] = s;
    return s;
}

void hs_sim_free(hs_sim_t *s)
{
    if (!s)
        return;
    for (int i = 0; i < MAX_BOARDS; i++)
        if (boards[i] == s)
            boards[i] = NULL;
    if (!s->dead)
        avr_terminate(s->avr);
    free(s->avr);
    free(s);
}

uint64_t hs_sim_cycle(const hs_sim_t *s) { return s->base + s->avr->cycle; }
uint32_t hs_sim_frequency(const hs_sim_t *s) { return s->avr->frequency; }
const char *hs_sim_error(const hs_sim_t *s) { return s->error; }
uint32_t hs_sim_resets(const hs_sim_t *s) { return s->resets; }
uint32_t hs_sim_pc(const hs_sim_t *s) { return s->avr->pc; }

void hs_sim_profile(hs_sim_t *s, uint32_t *cycles_per_word, uint32_t words)
{
    s->prof = cycles_per_word;
    s->prof_words = cycles_per_word ? words : 0u;
    s->prof_asleep = 0;
}

uint64_t hs_sim_profile_asleep(const hs_sim_t *s) { return s->prof_asleep; }

void hs_sim_trace(hs_sim_t *s, uint32_t *pairs, uint32_t cap)
{
    s->trace = pairs;
    s->trace_cap = pairs ? cap : 0u;
    s->trace_n = 0;
}

uint32_t hs_sim_trace_count(const hs_sim_t *s) { return s->trace_n; }


/* simavr stores an EEPROM cell at once and EEWE never reads busy; the chip
 * keeps EEWE set for its write time (8.5 ms). With a write time set, EEWE
 * stays set that long after each write, so the firmware sees the chip's timing. */
static avr_cycle_count_t eewe_done(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)when;
    (void)param;
    avr->data[EECR_DATA_ADDR] &= (uint8_t)~EECR_EEWE;
    return 0;
}

static void on_eecr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    hs_sim_t *s = param;
    uint8_t busy = avr->data[EECR_DATA_ADDR] & EECR_EEWE;
    if (busy) /* the chip ignores a write started while one is under way */
        v = (uint8_t)(v & ~EECR_EEWE);
    s->eecr_write(avr, addr, v, s->eecr_param);
    if (busy || ((v & EECR_EEWE) && s->ee_write_us)) {
        avr->data[EECR_DATA_ADDR] |= EECR_EEWE;
        if (!busy)
            avr_cycle_timer_register_usec(avr, s->ee_write_us, eewe_done, s);
    }
}

void hs_sim_eeprom_write_us(hs_sim_t *s, uint32_t us)
{
    s->ee_write_us = us;
}

void hs_sim_reset(hs_sim_t *s, uint8_t mcucsr)
{
    if (s->dead)
        return;
    sim_now(s);
    avr_reset(s->avr); /* calls on_reset: counted, recorded, re-armed below */
    s->avr->data[MCUCSR_DATA_ADDR] = mcucsr;
    sim_now(s);
    rearm(s);
}

int hs_sim_sram(hs_sim_t *s, uint16_t addr, int value)
{
    if (addr <= s->avr->ioend || addr > s->avr->ramend)
        return -1;
    if (value >= 0)
        s->avr->data[addr] = (uint8_t)value;
    return s->avr->data[addr];
}

void hs_sim_drop_txc(hs_sim_t *s, uint32_t n)
{
    s->drop_txc = n;
}

uint32_t hs_sim_txc_dropped(const hs_sim_t *s)
{
    return s->txc_dropped;
}

int hs_sim_eeprom_read(hs_sim_t *s, uint16_t addr, uint8_t *out, int n)
{
    /* simavr 1.6 returns -1 for a good GET too: success is the pointer it sets */
    avr_eeprom_desc_t d = {.ee = NULL, .offset = addr, .size = (uint32_t)n};
    if (n <= 0 || avr_ioctl(s->avr, AVR_IOCTL_EEPROM_GET, &d) == -2 || !d.ee)
        return 0;
    memcpy(out, d.ee, (size_t)n);
    return n;
}


static avr_cycle_count_t limit_fire(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    return 0; /* only bounds simavr's sleep so run() stops on time */
}

int hs_sim_run(hs_sim_t *s, uint64_t until_cycle, uint32_t stop_mask)
{
    if (s->dead)
        return s->dead;
    s->stop_mask = stop_mask;
    s->stop_hit = 0;
    uint64_t now = sim_now(s);
    if (until_cycle > now) {
        avr_cycle_timer_cancel(s->avr, limit_fire, s);
        avr_cycle_timer_register(s->avr, until_cycle - now, limit_fire, s);
    }
    for (;;) {
        if (sim_now(s) >= until_cycle)
            return HS_STOP_LIMIT;
        int state;
        if (s->trace && s->trace_n < s->trace_cap) {
            s->trace[2u * s->trace_n] = (uint32_t)sim_now(s);
            s->trace[2u * s->trace_n + 1u] = s->avr->pc;
            s->trace_n++;
        }
        if (s->prof) {
            avr_flashaddr_t pc = s->avr->pc;
            avr_cycle_count_t c0 = s->avr->cycle;
            int asleep = s->avr->state == cpu_Sleeping;
            state = avr_run(s->avr);
            if (s->avr->cycle > c0) {
                uint32_t d = (uint32_t)(s->avr->cycle - c0);
                /* SLEEP sleeps within its own step */
                if (asleep || s->avr->state == cpu_Sleeping)
                    s->prof_asleep += d;
                else if (pc / 2u < s->prof_words)
                    s->prof[pc / 2u] += d;
            }
        } else {
            state = avr_run(s->avr);
        }
        if (s->need_rearm) {
            sim_now(s);
            rearm(s);
            now = sim_now(s);
            if (until_cycle > now)
                avr_cycle_timer_register(s->avr, until_cycle - now, limit_fire, s);
        }
        if (state == cpu_Done) {
            /* simavr has already torn the core down (avr_terminate) */
            snprintf(s->error, sizeof s->error, "firmware stopped: sleep with interrupts disabled");
            s->dead = HS_STOP_DONE;
            return HS_STOP_DONE;
        }
        if (state == cpu_Crashed) {
            snprintf(s->error, sizeof s->error, "simavr crash at pc 0x%05x: %s", (unsigned)s->avr->pc, last_log);
            s->dead = HS_STOP_CRASHED;
            return HS_STOP_CRASHED;
        }
        if (s->stop_hit)
            return HS_STOP_EVENT;
        if (s->ev_count >= EV_CAP - EV_SLACK)
            return HS_STOP_FULL;
    }
}

int hs_sim_watch_pin(hs_sim_t *s, char port, int bit, uint32_t tag, int flags)
{
    if (s->n_pins == MAX_PINS || bit < 0 || bit > 7)
        return -1;
    avr_irq_t *irq = avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
    if (!irq)
        return -1;
    pin_t *p = &s->pins[s->n_pins++];
    p->s = s;
    p->port = port;
    p->bit = bit;
    p->tag = tag;
    p->flags = flags;
    p->level = hs_sim_pin_level(s, port, bit) == 1;
    p->rose_at = sim_now(s);
    avr_irq_register_notify(irq, on_pin, p);
    return 0;
}

int hs_sim_pin_level(const hs_sim_t *s, char port, int bit)
{
    avr_ioport_state_t st;
    if (avr_ioctl(s->avr, AVR_IOCTL_IOPORT_GETSTATE(port), &st) != 0)
        return -1;
    return (st.ddr >> bit) & 1 ? (st.port >> bit) & 1 : (st.pin >> bit) & 1;
}

int hs_sim_inject(hs_sim_t *s, int uart, uint64_t at_cycle, uint32_t cycles_per_byte,
                  const uint8_t *bytes, int n, uint16_t flags)
{
    if (uart < 0 || uart > 1 || s->dead)
        return 0;
    inj_t *q = &s->inj[uart];
    int i;
    for (i = 0; i < n && q->count < INJ_CAP; i++) {
        inj_entry_t *e = &q->q[(q->head + q->count) % INJ_CAP];
        e->at = at_cycle ? at_cycle + (uint64_t)i * cycles_per_byte : 0;
        e->cpb = cycles_per_byte;
        e->val = (uint16_t)(bytes[i] | (flags & 0xFF00));
        q->count++;
    }
    arm(q);
    return i;
}

int hs_sim_inject_pending(const hs_sim_t *s, int uart)
{
    return (uart == 0 || uart == 1) ? (int)s->inj[uart].count : 0;
}

int hs_sim_drain(hs_sim_t *s, hs_sim_event_t *out, int max)
{
    int n = 0;
    while (n < max && s->ev_count) {
        out[n++] = s->ev[s->ev_head];
        s->ev_head = (s->ev_head + 1) % EV_CAP;
        s->ev_count--;
    }
    return n;
}

void hs_sim_force_hang(hs_sim_t *s, int keep_interrupts)
{
    /* rjmp .-2 (0xCFFF) in the last flash word, which the firmware never uses */
    avr_flashaddr_t at = s->avr->flashend - 1;
    s->avr->flash[at] = 0xFF;
    s->avr->flash[at + 1] = 0xCF;
    s->avr->pc = at;
    s->avr->state = cpu_Running; /* it may have been asleep */
    if (!keep_interrupts)
        s->avr->sreg[S_I] = 0;
}
