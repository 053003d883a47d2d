/*
 * harness.c: run the fsr_board firmware in simavr with UART0 on a pseudo-terminal.
 *
 *   harness [--realtime] [--drift-ppm N] [--no-reset-on-open] firmware.elf
 *
 * - an ATmega328P at 16 MHz, VCC = AVCC = AREF = 5000 mV (simavr's default is 3300 mV);
 * - UART0 bridged to a pty by simavr's uart_pty part; the slave path is printed on a line of
 *   its own ("/dev/pts/N") so the caller does not need the shared simavr-uart0 symlink;
 * - ADC inputs from stdin lines "<channel> <millivolts>" (e.g. "0 2500"), answered on every
 *   conversion through ADC_IRQ_OUT_TRIGGER;
 * - --realtime: a 1 ms cycle timer sleeps while simulated time is ahead of the wall clock
 *   (simavr only paces itself on SLEEP, and Arduino busy-waits, so it would otherwise run
 *   several times faster than real time);
 * - --drift-ppm N (with --realtime): the AVR's clock runs N ppm fast against the wall clock
 *   (negative: slow), as a real board's resonator does, paced every 100 us instead of 1 ms so
 *   a sample's simulated time is its wall time to within that; each reset on open prints
 *   "boot <CLOCK_MONOTONIC seconds>" on stdout, the wall time of the AVR's cycle 0, so a test
 *   knows the truth a host's clock fit should find, and a stdin line "lag" is answered with
 *   "lag <seconds> behind <fraction>": the most the simulation fell behind that clock since
 *   the reset (after its first 0.5 s), and the fraction of its pacing checks that found it
 *   over 100 us behind; only while it keeps up is its clock the one asked for (a moment
 *   behind, it catches up at its full speed, several times real time: those frames are late,
 *   as a delayed frame is, never early);
 * - like an Uno's DTR auto-reset, the AVR is reset when the host opens the pty (seen as the
 *   master's POLLHUP clearing), after a 20 ms "bootloader" pause, so every open gets a fresh
 *   banner after pyserial has flushed its input. While no host has the port open the AVR is
 *   paused and stale output is discarded, as an Uno's USB bridge drops bytes nobody reads.
 *   --no-reset-on-open turns all that off (the AVR runs from the start);
 * - SIGINT/SIGTERM stop the run; the pty thread then gets ~200 ms to drain its FIFO.
 *
 * Test-only code linked against simavr (GPL-3); it is not part of the released Python package.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_time.h"
#include "uart_pty.h"

DEFINE_FIFO(uint8_t, uart_pty_fifo); /* the FIFO helpers, to drop output nobody will read */

#define N_CHANNELS 8

static volatile sig_atomic_t stop_requested = 0;
static volatile int reset_requested = 0;
static volatile int port_open = 1; /* cleared by watch_open() until a host opens the pty */
static avr_cycle_count_t cycle_base = 0; /* simulated cycle at the last (re)start */
static volatile int millivolts[N_CHANNELS];
static avr_irq_t *adc_irq_base;
static struct timespec wall_start;
static double drift = 0.0; /* --drift-ppm / 1e6: simulated seconds per wall second, minus 1 */
static avr_cycle_count_t pace_cycles = 16000; /* cycles between pacing checks */
static volatile double max_behind = 0.0; /* the most the simulation lagged the paced clock */
static volatile unsigned long paced = 0, behind = 0; /* pacing checks since the reset, and those
                                                       that found it over 100 us behind */
static avr_t *avr;
static uart_pty_t uart_pty;

static void on_signal(int sig) {
	(void)sig;
	stop_requested = 1;
}

static double wall_seconds(void) {
	struct timespec now;
	clock_gettime(CLOCK_MONOTONIC, &now);
	return (double)(now.tv_sec - wall_start.tv_sec) + 1e-9 * (double)(now.tv_nsec - wall_start.tv_nsec);
}

/* The ADC asks which voltage sits on the selected input: answer from the stdin table. */
static void on_adc_trigger(struct avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq;
	(void)param;
	union {
		avr_adc_mux_t mux;
		uint32_t v;
	} e = {.v = value};
	if (e.mux.kind == ADC_MUX_SINGLE && e.mux.src < N_CHANNELS)
		avr_raise_irq(adc_irq_base + ADC_IRQ_ADC0 + e.mux.src, (uint32_t)millivolts[e.mux.src]);
}

/* Real-time pacing: hold the simulation back while it is ahead of the wall clock. */
static avr_cycle_count_t pace(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)param;
	double sim_s = (double)(when - cycle_base) / (double)a->frequency;
	double ahead = sim_s / (1.0 + drift) - wall_seconds();
	if (sim_s > 0.5) {
		if (-ahead > max_behind) max_behind = -ahead;
		paced++;
		if (-ahead > 100e-6) behind++;
	}
	if (ahead > 20e-6) { /* shorter sleeps cost more than they keep */
		struct timespec ts = {.tv_sec = (time_t)ahead, .tv_nsec = (long)((ahead - (time_t)ahead) * 1e9)};
		nanosleep(&ts, NULL);
	}
	return when + pace_cycles;
}

static void *read_stdin(void *arg) {
	(void)arg;
	char line[128];
	while (fgets(line, sizeof line, stdin)) {
		int channel, mv;
		if (strncmp(line, "quit", 4) == 0) break;
		if (strncmp(line, "lag", 3) == 0) {
			printf("lag %.9f behind %.6f\n", max_behind, paced ? (double)behind / (double)paced : 0.0);
			fflush(stdout);
			continue;
		}
		if (sscanf(line, "%d %d", &channel, &mv) == 2 && channel >= 0 && channel < N_CHANNELS) {
			if (mv < 0) mv = 0;
			if (mv > 5000) mv = 5000;
			millivolts[channel] = mv;
		} else {
			fprintf(stderr, "harness: ignored input line: %s", line);
		}
	}
	stop_requested = 1; /* stdin closed (the test went away) or "quit": end the run */
	return NULL;
}

/* Watch the pty master: POLLHUP while no host has the slave open; its end is a port open. */
static void *watch_open(void *arg) {
	(void)arg;
	int was_open = 0;
	while (!stop_requested) {
		struct pollfd p = {.fd = uart_pty.pty.s, .events = 0};
		poll(&p, 1, 0);
		int open_now = !(p.revents & POLLHUP);
		if (open_now && !was_open) {
			struct timespec boot = {.tv_sec = 0, .tv_nsec = 20 * 1000 * 1000};
			nanosleep(&boot, NULL);
			reset_requested = 1;
			port_open = 1;
		} else if (!open_now) {
			port_open = 0;
		}
		was_open = open_now;
		struct timespec tick = {.tv_sec = 0, .tv_nsec = 1000 * 1000};
		nanosleep(&tick, NULL);
	}
	return NULL;
}

int main(int argc, char **argv) {
	int realtime = 0, reset_on_open = 1;
	const char *elf = NULL;
	for (int i = 1; i < argc; i++) {
		if (strcmp(argv[i], "--realtime") == 0) realtime = 1;
		else if (strcmp(argv[i], "--drift-ppm") == 0 && i + 1 < argc) drift = atof(argv[++i]) * 1e-6;
		else if (strcmp(argv[i], "--no-reset-on-open") == 0) reset_on_open = 0;
		else elf = argv[i];
	}
	if (!elf) {
		fprintf(stderr, "usage: %s [--realtime] [--drift-ppm N] [--no-reset-on-open] firmware.elf\n", argv[0]);
		return 2;
	}
	struct sigaction sa;
	memset(&sa, 0, sizeof sa);
	sa.sa_handler = on_signal;
	sigaction(SIGINT, &sa, NULL); /* uart_pty_stop() and Ctrl-C send SIGINT: must not kill us */
	sigaction(SIGTERM, &sa, NULL);

	elf_firmware_t fw;
	memset(&fw, 0, sizeof fw);
	if (elf_read_firmware(elf, &fw) != 0) {
		fprintf(stderr, "harness: cannot read %s\n", elf);
		return 1;
	}
	avr = avr_make_mcu_by_name("atmega328p");
	if (!avr) {
		fprintf(stderr, "harness: simavr has no atmega328p\n");
		return 1;
	}
	avr_init(avr);
	fw.frequency = 16000000;
	strcpy(fw.mmcu, "atmega328p");
	avr_load_firmware(avr, &fw);
	avr->frequency = 16000000;
	avr->vcc = avr->avcc = avr->aref = 5000;

	adc_irq_base = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, 0);
	avr_irq_register_notify(adc_irq_base + ADC_IRQ_OUT_TRIGGER, on_adc_trigger, NULL);

	uart_pty_init(avr, &uart_pty);
	uart_pty_connect(&uart_pty, '0');
	printf("%s\n", uart_pty.pty.slavename);
	fflush(stdout);

	pthread_t input_thread;
	pthread_create(&input_thread, NULL, read_stdin, NULL);
	pthread_detach(input_thread);

	pthread_t open_thread;
	if (reset_on_open) {
		port_open = 0;
		pthread_create(&open_thread, NULL, watch_open, NULL);
		pthread_detach(open_thread);
	}

	if (drift != 0.0) {
		pace_cycles = avr->frequency / 10000;
		/* 10000 sleeps a second: the default 50 us timer slack would cost half of each
		 * second and let the simulation fall behind the wall clock */
		prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
	} else {
		pace_cycles = avr->frequency / 1000;
	}
	clock_gettime(CLOCK_MONOTONIC, &wall_start);
	cycle_base = avr->cycle;
	if (realtime) avr_cycle_timer_register(avr, pace_cycles, pace, NULL);

	int state = cpu_Running;
	while (!stop_requested && state != cpu_Done && state != cpu_Crashed) {
		if (!port_open) { /* nobody listening: hold the AVR, as if unpowered */
			struct timespec idle = {.tv_sec = 0, .tv_nsec = 1000 * 1000};
			nanosleep(&idle, NULL);
			continue;
		}
		if (reset_requested) { /* the host opened the port: reboot, as DTR does on an Uno */
			reset_requested = 0;
			uart_pty_fifo_reset(&uart_pty.pty.out);
			tcflush(uart_pty.pty.s, TCOFLUSH);
			avr_reset(avr);
			clock_gettime(CLOCK_MONOTONIC, &wall_start);
			cycle_base = avr->cycle;
			max_behind = 0.0;
			paced = behind = 0;
			if (realtime) {
				avr_cycle_timer_cancel(avr, pace, NULL);
				avr_cycle_timer_register(avr, pace_cycles, pace, NULL);
			}
			if (drift != 0.0) {
				printf("boot %.9f\n", (double)wall_start.tv_sec + 1e-9 * (double)wall_start.tv_nsec);
				fflush(stdout);
			}
			state = cpu_Running;
		}
		state = avr_run(avr);
	}

	struct timespec drain = {.tv_sec = 0, .tv_nsec = 200 * 1000 * 1000};
	nanosleep(&drain, NULL); /* let the pty thread flush what the firmware already sent */
	fflush(stdout);
	return state == cpu_Crashed ? 1 : 0;
}
