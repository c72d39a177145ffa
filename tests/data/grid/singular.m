function mpc = singular
% Test data: a connected 3-bus network whose extended admittance matrix Y_bb is singular.
% Generators on buses 1 and 2 (x'_d = 0.1) feed bus 3 through x = 0.1 lines; bus 3 carries no
% load and a 1000 MVAr capacitor (b = 10 pu). In susceptance form Y_bb = -j S with
% S = [20 0 -10; 0 20 -10; -10 -10 20-10], det S = 4000 - 400 b = 0. Ybus alone is regular,
% and the case's solution is exact (Vm3 = 2: 10 V^2 - 20 V = 0 at bus 3; each generator absorbs
% 1000 MVAr): the mismatch check passes and the reduction is what fails.
mpc.version = '2';
mpc.baseMVA = 100;
mpc.bus = [
	1	3	0	0	0	0	1	1	0	345	1	1.1	0.9;
	2	2	0	0	0	0	1	1	0	345	1	1.1	0.9;
	3	1	0	0	0	1000	1	2	0	345	1	1.1	0.9;
];
mpc.gen = [
	1	0	-1000	300	-300	1	100	1	250	0;
	2	0	-1000	300	-300	1	100	1	250	0;
];
mpc.branch = [
	1	3	0	0.1	0	250	250	250	0	0	1	-360	360;
	2	3	0	0.1	0	250	250	250	0	0	1	-360	360;
];
mpc.gen_dyn = [
	0.1	5	1;
	0.1	5	1;
];
