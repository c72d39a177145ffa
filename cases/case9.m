function mpc = case9
%CASE9    IEEE 9-bus (WSCC 3-machine) system: power flow data with the machines' dynamic data.
%
%   Power flow data (mpc.bus, mpc.gen, mpc.branch): MATPOWER's case9.m (format version 2),
%   transcribed from memory of that file by the vsmsync authors. MATPOWER's own header cites
%   J. H. Chow (ed.), "Time-Scale Modeling of Dynamic Networks with Applications to Power
%   Systems", Springer, 1982, p. 70, which in turn comes from R. P. Schulz, A. E. Turner and
%   D. N. Ewart, "Long Term Power System Dynamics", EPRI Report 90-7-0, 1974. It is the WSCC
%   system of P. M. Anderson and A. A. Fouad, "Power System Control and Stability", Iowa
%   State University Press, 1977 (2nd ed. IEEE Press/Wiley, 2003), Fig. 2.18, with its buses
%   renumbered (A&F 5, 6, 7, 8, 9 are MATPOWER 9, 5, 8, 7, 6).
%   Changed from MATPOWER's file: its Vm = 1, Va = 0 are a flat start, not a solution; here
%   Vm, Va, the slack Pg and all Qg are the solved AC power flow (vsm-grid --solve-pf on
%   MATPOWER's data, tests/data/grid/case9_matpower.m; it agrees with MATPOWER runpf's printed
%   solution and with Anderson & Fouad's Fig. 2.19 to their printed digits). The gencost of
%   MATPOWER's file is left out (not used).
%   Dynamic data (mpc.gen_dyn, one row [x'_d H D] per mpc.gen row): x'_d (pu on 100 MVA) and
%   H (s, on 100 MVA) of the three machines from Anderson & Fouad, Table 2.1 (x'_d = 0.0608,
%   0.1198, 0.1813; H = 23.64, 6.4, 3.01). A&F's classical model has no damping; D = 2 (pu)
%   for every machine is vsmsync's choice (light damping, so that the natural response
%   rings), not from the source.
%   Uncertain: the figure and table numbers in A&F are given from memory; every value here was
%   transcribed from memory, with no copy of the sources at hand. Checks: the solved power
%   flow agrees with A&F's and MATPOWER's printed solutions to their digits, and the EMFs
%   (1.0566 at 2.27 deg, 1.0502 at 19.73 deg, 1.0170 at 13.17 deg) with A&F's.
%   mpc.ref_freq = 60 Hz (WSCC, North America).

%% MATPOWER Case Format : Version 2
mpc.version = '2';

%%-----  Power Flow Data  -----%%
%% system MVA base
mpc.baseMVA = 100;

%% nominal frequency, Hz
mpc.ref_freq = 60;

%% bus data
%	bus_i	type	Pd	Qd	Gs	Bs	area	Vm	Va	baseKV	zone	Vmax	Vmin
mpc.bus = [
	1	3	0	0	0	0	1	1.04	0	345	1	1.1	0.9;
	2	2	0	0	0	0	1	1.025	9.2800055	345	1	1.1	0.9;
	3	2	0	0	0	0	1	1.025	4.6647513	345	1	1.1	0.9;
	4	1	0	0	0	0	1	1.02578839	-2.2167878	345	1	1.1	0.9;
	5	1	90	30	0	0	1	1.01265432	-3.6873962	345	1	1.1	0.9;
	6	1	0	0	0	0	1	1.03235295	1.9667161	345	1	1.1	0.9;
	7	1	100	35	0	0	1	1.01588258	0.7275361	345	1	1.1	0.9;
	8	1	0	0	0	0	1	1.02576937	3.7197012	345	1	1.1	0.9;
	9	1	125	50	0	0	1	0.99563086	-3.9888053	345	1	1.1	0.9;
];

%% generator data
%	bus	Pg	Qg	Qmax	Qmin	Vg	mBase	status	Pmax	Pmin	Pc1	Pc2	Qc1min	Qc1max	Qc2min	Qc2max	ramp_agc	ramp_10	ramp_30	ramp_q	apf
mpc.gen = [
	1	71.641021	27.045924	300	-300	1.04	100	1	250	10	0	0	0	0	0	0	0	0	0	0	0;
	2	163	6.653660	300	-300	1.025	100	1	300	10	0	0	0	0	0	0	0	0	0	0	0;
	3	85	-10.859709	300	-300	1.025	100	1	270	10	0	0	0	0	0	0	0	0	0	0	0;
];

%% branch data
%	fbus	tbus	r	x	b	rateA	rateB	rateC	ratio	angle	status	angmin	angmax
mpc.branch = [
	1	4	0	0.0576	0	250	250	250	0	0	1	-360	360;
	4	5	0.017	0.092	0.158	250	250	250	0	0	1	-360	360;
	5	6	0.039	0.17	0.358	150	150	150	0	0	1	-360	360;
	3	6	0	0.0586	0	300	300	300	0	0	1	-360	360;
	6	7	0.0119	0.1008	0.209	150	150	150	0	0	1	-360	360;
	7	8	0.0085	0.072	0.149	250	250	250	0	0	1	-360	360;
	8	2	0	0.0625	0	250	250	250	0	0	1	-360	360;
	8	9	0.032	0.161	0.306	250	250	250	0	0	1	-360	360;
	9	4	0.01	0.085	0.176	250	250	250	0	0	1	-360	360;
];

%%-----  Machine data  -----%%
%% [x'_d (pu, 100 MVA)  H (s, 100 MVA)  D (pu)] per mpc.gen row (Anderson & Fouad; D chosen)
mpc.gen_dyn = [
	0.0608	23.64	2;
	0.1198	6.4	2;
	0.1813	3.01	2;
];
